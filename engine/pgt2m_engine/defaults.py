"""Generation defaults, in one place: the engine, the CLI, the add-on and the benchmarks import
them, so a changed default changes everywhere (and the docs test compares them with README)."""

SECONDS = 6.0
MIN_SECONDS, MAX_SECONDS = 1.0, 120.0  # past one window (10 s) in overlapping windows, linear in time
SAMPLER = "ddim"
STEPS = 8  # probes: 108/129 seed-checks at 8 DDIM steps, 106 at 10, 105 at 20 (docs/model.md)
GUIDANCE = 1.5  # probes: 16/27 seed-checks at 1.5 vs 15/27 at 2.5 (docs/model.md)
POSE_STRENGTH = 1.0  # the guide pose is the pose at its frame
TURN_STRENGTH = 1.0  # a sub-action turns as far as its words (text/stated_turns.py) or the corpus (memory/action_stats.py) say
MAX_GUIDANCE = 20.0  # beyond this classifier-free guidance only amplifies noise
MAX_SEED = 2**31 - 1  # seeds are 0..MAX_SEED: the most a Blender IntProperty (32-bit signed) holds, so every seed fits the add-on
FPS_CHOICES = (20, 24, 25, 30, 50, 60)  # frame rates a clip is written at (generated at 20)
# the demo's BVH: Blender's default scene rate, as its BVH importer puts one file frame on each
# scene frame (a 20 fps file plays 5/6 as long in a 24 fps scene)
DEMO_BVH_FPS = 24
# m: what a sitting body sits on (support.py): a chair's seat. The corpus's only sitting (CMU 01_08,
# on playground equipment, lowered until the dangling feet reach the floor) sits at that height.
SEAT_HEIGHT = 0.45
MAX_SEAT_HEIGHT = 1.5  # m: a bar stool is 0.75
