"""The default tolerances and bounds of a fit and of the fine alignment, in one place.

They are the fitting's own (:class:`~dockctl.host.fitting.FitOptions`,
:class:`~dockctl.host.fitting.AlignSettings`) and the machine configuration's when its
``fitting`` section leaves a key out (configs/machine.yaml states the same values). This
module imports nothing, so the machine configuration reads it without loading the fitting.
"""

RESIDUAL_TOLERANCE_MM = 0.2
ENCODER_TOLERANCE_MM = 0.5
ENCODER_TOLERANCE_DEG = 0.05
ALIGN_TOLERANCE_MM = 0.02
ALIGN_TOLERANCE_DEG = 0.01
ALIGN_MAX_ITERATIONS = 3
ALIGN_MAX_CORRECTION_MM = 2.0
ALIGN_MAX_CORRECTION_DEG = 0.2
