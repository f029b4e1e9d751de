cameras:
  - name: left
    source: v4l2:/dev/video0?width=1280&height=720
    pattern: chessboard:9x6:0.025
    gate: { mode: sometimes }
    colour: blue
