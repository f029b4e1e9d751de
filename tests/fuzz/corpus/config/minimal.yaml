socket: /run/calibd/control.sock
state_dir: /var/lib/calibd
cameras:
  - name: left
    source: replay:/data/left?fps=30
    pattern: chessboard:9x6:0.025
    output: left.yaml
