"""Neural networks of section 2.4: the image-to-motion encoder-decoders and the digit classifier.

``build(name, head, image_size)`` returns a :class:`MotionNet` for each name of :data:`NAMES`.
"""

from __future__ import annotations

from dmptools.nets.architectures import CIMEDNet, CIMEDNetPlus, IMEDNet, MotionNet, VIMEDNet
from dmptools.nets.classifier import DigitClassifier, accuracy, train_classifier
from dmptools.nets.head import ParameterHead, head_for, tau_floor
from dmptools.primitives import ALDMP, DMP

NAMES = ("imednet", "cimednet-fc", "cimednet", "cimednet-plus", "vimednet")
VARIABLE_SIZE = ("cimednet-plus", "vimednet")

# Trainable parameters the dissertation gives (2.4, 2.5.2.1) for 40 x 40 inputs and 55 outputs,
# and for 56 outputs (AL-DMP): 36 more for IMEDNet and CIMEDNet, 46 more for VIMEDNet.
PUBLISHED_PARAMETERS = {"imednet": 6_381_335, "cimednet-fc": 27_615, "cimednet": 720_955,
                        "cimednet-plus": 8_015, "vimednet": 642_260}
PUBLISHED_CIMEDNET_BY_SIZE = {60: 8_880_815, 80: 26_640_815, 120: 90_980_815}


def default_spec(head: str) -> DMP | ALDMP:
    """The planar writing primitive of a head: DMP (55 parameters) or normalized AL-DMP (56)."""
    if head == "dmp":
        return DMP()
    if head == "aldmp":
        return ALDMP()
    raise ValueError(f"head must be 'dmp' or 'aldmp', got {head!r}")


def build(name: str, head: str = "dmp", image_size: int = 40, spec: DMP | ALDMP | None = None) -> MotionNet:
    """The network ``name`` with a ``head`` of 55 ("dmp") or 56 ("aldmp") outputs.

    ``image_size`` fixes the input of imednet, cimednet-fc and cimednet; cimednet-plus and
    vimednet take any size (it is recorded as the training size). ``spec`` overrides the
    default primitive of the head (its parameter count and tau floor).
    """
    spec = default_spec(head) if spec is None else spec
    if (head == "dmp") != isinstance(spec, DMP):
        raise ValueError(f"head {head!r} does not match a {type(spec).__name__} spec")
    if not isinstance(image_size, int) or image_size < 16:
        raise ValueError(f"image_size must be an integer >= 16 px, got {image_size!r}")
    P = spec.n_params
    bodies = {
        "imednet": lambda: IMEDNet(P, image_size),
        "cimednet-fc": lambda: CIMEDNet(P, image_size, fc_encoder=False),
        "cimednet": lambda: CIMEDNet(P, image_size, fc_encoder=True),
        "cimednet-plus": lambda: CIMEDNetPlus(P),
        "vimednet": lambda: VIMEDNet(P),
    }
    if name not in bodies:
        raise ValueError(f"unknown network {name!r}; choose one of {', '.join(NAMES)}")
    return MotionNet(name, bodies[name](), head_for(spec), image_size, name in VARIABLE_SIZE)


def n_trainable(model) -> int:
    """Number of trainable parameters (buffers such as the head's standardisation excluded)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


__all__ = ["NAMES", "VARIABLE_SIZE", "PUBLISHED_PARAMETERS", "PUBLISHED_CIMEDNET_BY_SIZE", "build", "default_spec",
           "n_trainable", "MotionNet", "IMEDNet", "CIMEDNet", "CIMEDNetPlus", "VIMEDNet", "ParameterHead",
           "head_for", "tau_floor", "DigitClassifier", "accuracy", "train_classifier"]
