# Parameters of the feature_detector node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file feature_detector.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
feature_detector:
  ros__parameters:
    # image rate below half of this is degraded [Hz] (range 0 … 10000)
    expected_image_hz: 10.0
    # rejections this recent make the node degraded [s] (range 0.1 … 600)
    health_window_s: 5.0
    # sky mask image (nonzero = sky); empty: whole image
    mask_file: ""
    # OpenCV worker threads (1 is fastest at camera resolutions on a small computer shared with other nodes; 0 = OpenCV's default) (range 0 … 64)
    opencv_threads: 1
    # publish the HMM score map as mono8
    publish_debug_image: false
    detector:
      # CMO line length (odd); targets narrower respond [px] (range 3 … 31)
      structuring_length: 5
      # 'both', 'dark' (dark on bright) or 'bright'
      polarity: "dark"
      # 3×3 binomial pre-filter matched to the PSF
      presmooth: true
      # local-contrast window (pooled px) [px] (range 4 … 512)
      noise_window: 32
      # smallest local std [gray levels] (range 0.01 … 100)
      noise_floor: 1.0
      # refresh local statistics this often [frames] (range 1 … 1000)
      statistics_every_frames: 4
      # single-frame SNR cap (range 0.1 … 100)
      snr_clip: 6.0
      # α of the HMM recursion (range 0 … 0.999)
      forgetting: 0.85
      # β: SNR that counts as no evidence (range 0 … 100)
      evidence_bias: 2.0
      # HMM score to confirm (> snr_clip − β rejects 1-frame clutter) (range 0.01 … 1000)
      detection_threshold: 4.5
      # ranked candidates per frame (range 1 … 20)
      max_candidates: 1
      # between ranked candidates [px] (range 1 … 1000)
      min_separation_px: 16
      # track association gate [px] (range 0.5 … 1000)
      gate_px: 12.0
      # a track coasts this many frames, then drops [frames] (range 0 … 1000)
      max_missed_frames: 5
      # mono16 → 8 bit right shift [bits] (range 0 … 8)
      mono16_shift: 8
      # while a track is held, search the rest of the frame once in this many frames; every frame the window around the track (1 = whole frame every frame) [frames] (range 1 … 1000)
      search_every_frames: 4
      # spread that search over the frames, one horizontal strip each (no frame costs a whole search); false: the whole frame every search_every_frames-th frame
      search_strips: true
      # half size of the tracking window (≥ gate_px + 2 · structuring_length) [px] (range 8 … 4096)
      track_window_px: 48
      # fused numba SNR + HMM kernel (false: the OpenCV reference)
      compiled: true
