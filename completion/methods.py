"""The names of the completion methods, without loading any of them (the CLI lists them)."""

BASELINE_NAMES = ("none", "mirror", "box")  # completion.baselines.BASELINES, same order
METHODS = ("symmetric", "pfnet", *BASELINE_NAMES)
DEFAULT_METHOD = "symmetric"  # PF-Net fused with the mirror image (completion.symmetric)
