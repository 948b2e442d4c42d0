"""The tunables of segmentation, as data: one dict shared by the table fit (`table`), the depth conditioning
(`depth_conditioning`), the clustering (`clustering`, `separation`) and `segmentation.segment`, which takes
overrides of any of them (``segment(observation, {"link_distance": 0.01})``)."""

from __future__ import annotations

#: Tunables of segmentation, as data (metres unless said otherwise).
SEGMENTATION_PARAMS: dict[str, float] = {
    "height_bin": 0.005,          # histogram bin for the horizontal-surface search
    "peak_fraction": 0.3,         # a surface must hold this fraction of the biggest peak's points
    "crop_half_height": 0.02,     # points within ± this of the peak go to RANSAC
    "sample_stride": 3,           # the plane is fitted on every 3rd pixel of every 3rd row
    "ransac_points": 3000,        # at most this many (evenly strided) points go to RANSAC (least squares refines)
    "ransac_threshold": 0.004,
    "ransac_iterations": 300,
    "min_normal_z": 0.9,          # the table plane must be near-horizontal (cos of the tilt)
    "table_tolerance": 0.005,     # |height| below this = table
    "min_height": 0.004,          # object points are at least this far above the plane
    "max_height": 0.6,            # and at most this far (ignores things hanging over the table)
    "extent_percentile": 0.5,     # table extent = [p, 100 - p] percentiles of the table points
    "extent_margin": 0.01,
    "link_distance": 0.012,       # neighbouring pixels closer than this in 3-D are linked
    "min_pixels": 30,             # components smaller than this are speckle
    "noisy_min_pixels": 60,       # on a sensor's frame (smoothing ran): shadows and holes chip off bigger bits
    # depth conditioning (`condition_depth`), for sensor frames; a no-op on exact renders
    "smooth_above": 0.0005,       # edge-preserving smoothing runs when the table's height noise exceeds this
    "smooth_median": 3,           # median filter: pixel window (0 = none)
    "smooth_diameter": 5,         # bilateral filter: pixel window
    "smooth_range": 0.003,        # bilateral filter: depth difference (m) that halves a neighbour's weight ~
    "smooth_space": 2.0,          # bilateral filter: spatial sigma (pixels)
    "flying_jump": 0.02,          # a pixel this far (× depth in m, at least at 0.5 m) from both neighbours on
                                  # a row or column, and between them, is a flying pixel
    "fill_passes": 3,             # holes up to 2 × this many pixels across are filled (farthest neighbour)
    "rim_passes": 2,              # on a sensor's frame, rim pixels coloured like the table leave a candidate
                                  # (this many passes: the lateral jitter reaches about 2 px)
    "noise_heights": 5.0,         # object points are at least this many table-noise sigmas above the plane
    "separate": 1,                # separate touching objects (colour edges on concave creases, `separation`)
    "join_fragments": 1,          # 1: join a small fragment (a cap, a neck) to the touching candidate whose
                                  # catalogue model explains both (`occlusion`)
    "join_occluded": 0,           # 1: join the parts of an occluded object (`occlusion`: alike, hidden between,
                                  # one catalogue model explains both); off: on the benchmark piles it joined
                                  # two orange gears (a flat box model explains two coplanar discs) and
                                  # recovered no object
    "lazy_points": 1,             # back-project a candidate's points when an element first needs them (0: all
                                  # pixels above the table at once, before clustering: the same points)
}
