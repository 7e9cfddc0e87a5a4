"""The four hand-chosen swipes on the 5 cm box that give the paper's four tactile patterns,
shared by the engine tests."""

from devjax.tactile import Pattern

INIT = (-0.10, -0.10, 0.05)
MIRROR = (0.10, -0.10, 0.05)
BOX_HALF = 0.025
ORIGIN = (0.0, 0.0, BOX_HALF)

# Four hand-chosen swipes on the 5 cm box: (target, end, open).
CANONICAL = {
    Pattern.NO_TOUCH: ((-0.06, -0.06, 0.06), INIT, -1.0),  # passes behind and above
    Pattern.PUSH: ((0.06, 0.02, -0.02), MIRROR, -1.0),  # fingertips lead into the box
    Pattern.GRASP: ((0.02, 0.02, -0.02), INIT, -1.0),  # palm meets the box: reflex grasp
    Pattern.RELEASE: ((0.02, 0.02, -0.02), INIT, 0.75),  # the same, opening on the way back
}
