# visuomotor track --scenario examples/track_module.yaml --out out/track_hybrid --video
# A Leaf module with a printed top, tracked in hybrid mode (moving edges + KLT points) while the camera orbits
# from 0.5 to 0.8 m and the module slides 5 cm and turns 15° on the table; frames 70–79 fully occluded.
object: rear.m21
frames: 150
distance_m: [0.5, 0.8]
elevation_deg: [50, 80]
azimuth_deg: [-40, 40]
shake_m: 0.002
noise_sigma: 2.0
texture: true
object_shift_m: 0.05
object_turn_deg: 15
occlusion: [70, 80]
detector_noise_px: 3.0
init: {rotation_deg: 8}
tracker: {mode: hybrid}
seed: 0
