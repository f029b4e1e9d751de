# calibd configuration (/etc/calibd/calibd.yaml). Reload with `systemctl reload calibd`
# (SIGHUP): cameras added, removed or changed are started or stopped, the others keep
# running; a file with errors is refused and the running configuration stays.
# Check a file with `calibd --check-config --config FILE` (exit 0 valid, 2 invalid).

# Control socket (ignored under socket activation, where calibd.socket decides).
socket: /run/calibd/control.sock
# Besides root and calibd's own user, members of this group may use calibctl.
socket_group: calibd
# View journals and last calibrations, one directory per camera identity.
state_dir: /var/lib/calibd
# Logging: `level` for every component, and a component's own level where it needs
# another (v4l2, libcamera, replay, pipeline, daemon, web, socket: the name each
# line shows). Levels: trace | debug | info | warn | error | critical | off.
# `calibd --log-level LEVEL` overrides `level`; `log_level: LEVEL` is the older
# spelling of `log: { level: LEVEL }`.
log:
  level: info
  #v4l2: debug      # e.g. what a camera's driver does, step by step
# Control connections at once; idle ones (not watching) are closed after idle_timeout_s.
max_clients: 32
idle_timeout_s: 60
# Detection threads the cameras share (default: the machine's cores). A free thread
# takes the camera whose frame has waited longest; a camera replaying stills (or any
# lossless replay) gets a thread of its own beside them. 0: a thread per camera.
# Changes at a restart, not at a reload.
#detection_threads: 2

# The web page (off unless `listen` is set; `calibd --http ADDR` does the same): the live
# picture of each camera, the gate's decisions and the guidance, coverage and uncertainty
# maps, the accepted views and the operator's commands. Any client on this machine may use
# it; a client from elsewhere needs the token (`calibctl web` prints the URL with it; it is
# kept in state_dir/web.token). The unit blocks IP traffic: install the drop-in
# `calibd --print-http-dropin --config FILE` prints (it opens only what `listen` needs).
#http:
#  listen: "127.0.0.1:8080"   # IP:PORT, [IPv6]:PORT, localhost:PORT or PORT (loopback); 0.0.0.0: every interface
#  fps: 5                     # live picture frames per second (1..30)
#  width: 640                 # live picture width, px
#  max_streams: 32            # live pictures open at once; more are refused (503)

cameras:
  - name: front
    # v4l2:/dev/videoN or v4l2:by-id path, libcamera:<id or index>, replay:<dir|glob|video>?fps=N
    source: "v4l2:/dev/video0?width=1280&height=720&fps=30&format=YUYV"
    # chessboard:COLSxROWS:SQUARE_METRES, inner corners (a 10x7-square board is 9x6), or
    # charuco:COLSxROWS:SQUARE:MARKER:DICT[:legacy][:inverted], squares (a view may hold part
    # of a ChArUco board: the image corners can be reached), or Kalibr's AprilGrid,
    # aprilgrid:COLSxROWS:TAG_METRES:SPACING[:DICT] (tags; "kalibr:april_6x6.yaml" reads
    # Kalibr's target file)
    pattern: "chessboard:9x6:0.025"
    # Lens model: opencv5 (OpenCV's k1 k2 p1 p2 k3, "plumb_bob") | opencv8 (rational
    # k1 k2 p1 p2 k3 k4 k5 k6, "rational_polynomial") | fisheye (Kannala-Brandt
    # k1..k4 as cv::fisheye, "equidistant"). The output YAML names it and loads
    # as it is into cv::undistort or cv::fisheye. auto: the three fitted on the views,
    # the one with the fewest parameters not clearly worse in held-out error kept.
    model: opencv5
    # Relative paths are under state_dir. format: opencv (FileStorage) | ros (camera_info)
    output: front.yaml
    format: opencv
    # Kalibr's camchain.yaml of this camera, written with the output (k3 dropped: its
    # cost in pixels is logged and noted in the file). Relative paths under state_dir.
    # kalibr: front.camchain.yaml
    # Start capturing when calibd starts (else wait for `calibctl start`).
    autostart: true
    gate:
      # information: keep views that add coverage or information; none: keep every detection
      mode: information
      # On a video stream, the still frames that follow an accepted view are
      # averaged into it (up to this many, the accepted one included): its
      # corners' noise falls as 1/sqrt(frames). 1 turns it off.
      average_frames: 8
      # On a video stream a view is kept only when it brings at least this
      # fraction of what the best view the guidance could ask for would bring
      # (0.35); lower it to keep more views, 0 keeps every one that adds 1 %.
      min_gain_of_best: 0.35
      # ChArUco: the fewest corners (not all on one line) a view of part of the
      # board must hold (at least 6; clipped to the board's corner count).
      min_charuco_corners: 12
    stop:
      # Done when the worst 1-sigma projection uncertainty over the image is below
      # this (px) and the four image corners have been covered; 0 turns it off.
      target_uncertainty_px: 0.1
      require_image_corners: true
      # Alternatives: relative sigma of fx/fy (0 = off), a view budget (0 = none).
      max_relative_focal_sigma: 0
      max_views: 0
      # Never done with fewer views than this.
      min_views: 8
      # Never done, and the result carries a warning, while the reprojection RMS
      # is above this (px): a bent board, a wrong square size, blur (0 = off).
      max_rms_px: 1.0
      # Distance the uncertainty is quoted at, metres (0: the median board distance).
      working_distance_m: 0
      # Write the output when the stopping rule is met.
      save_when_done: true
    detector:
      method: classic          # classic | sb
      # When the fast search (a global threshold) misses a likely board: adaptive
      # thresholds (uneven light), then the sector-based detector; on a worker of
      # their own, so a slow one never holds up the next frame's fast search.
      adaptive_threshold: true
      fallback_sb: true
      max_search_width: 640    # search a downscaled copy of wider frames; 0 = never
      time_budget_ms: 40
      # Corners closer to the border than this (in squares) make a board partial;
      # at 0 only the refinement window decides (it shrinks to fit in the image).
      border_margin_squares: 0
      # A corner farther than this fraction of the square spacing from where its
      # neighbours put it (a quadratic fit to the 5x5 block around it, which
      # follows a fisheye's bend) is refined again or refuses the view.
      # max_grid_residual: 0.15
      # On a video, follow the board from the frame before (its corners
      # predicted, refined and checked as a search's; the search runs where
      # it is lost); false searches every frame.
      tracking: true
      # A ChArUco board followed too, by its corners' ids (off: searched in
      # every frame; the rendered gate session keeps worse views with it on).
      # tracking_charuco: false
    solver:
      fix_skew: true
      fix_k3: false
      fix_tangential: false
      max_iterations: 100
      threads: 1
      covariance: true
      # Robust solve: corners whose residual is beyond outlier_sigma times the
      # corner noise (1.4826 x the median absolute residual) and beyond
      # outlier_min_px are dropped and the problem solved again; a view whose
      # median corner is beyond that is dropped whole. The RMS is over the
      # corners kept. 0 turns it off (plain least squares).
      outlier_sigma: 5
      outlier_min_px: 1.0
      min_views: 3
      full_solve_every: 8      # every Nth solve starts from the closed form
    # Device controls locked for the whole session (names as the driver reports them).
    controls:
      auto_exposure: "1"
      exposure_time_absolute: "200"
      focus_automatic_continuous: "0"

# Rigs: cameras of cameras: above that see one board at once, calibrated together
# (each is still calibrated alone too; the rig starts from their calibrations).
# Every still, sharp detection of a rig's cameras is offered to it; frames of
# different cameras within sync_tolerance_ms of each other are one instant
# (V4L2 and libcamera capture timestamps; a replay's with ?clock=recording).
# Cameras that are not triggered together are up to half a frame period apart:
# only frames where the board is still in every camera that sees it count (the
# gate's stillness test, per camera), so hold the board still. Instants are
# journaled in state_dir (rig-NAME.jsonl) and survive restarts and kill -9.
# `calibctl --rig NAME status|views|discard ID|save [PATH]|reset`.
# rigs:
#   - name: stereo
#     cameras: [left, right]        # the first is the reference
#     sync_tolerance_ms: 8
#     output: stereo.yaml           # + stereo.camchain.yaml, stereo.NAME.ros.yaml beside it
#     stop:
#       # Done when each camera's pose, moved into the projection of a point the
#       # reference sees at distance_m (0: the boards' median depth), is below
#       # this 1-sigma (twice one camera's target: the rig's error adds to each
#       # camera's own), with at least min_instants; or at max_instants.
#       target_uncertainty_px: 0.2
#       distance_m: 0
#       min_instants: 6
#       max_instants: 200
