"""Neural parts of upathfinder (torch only from here): backbone, weights I/O, inference, training.

Example:
    >>> from upathfinder.nn import load_model
    >>> load_model("transpath").config.stages
    3
"""

from upathfinder.nn.compact import CompactNet
from upathfinder.nn.infer import make_input, predict_cf
from upathfinder.nn.model import ModelConfig, UPathNet, count_parameters, from_transpath
from upathfinder.nn.nets import build_model
from upathfinder.nn.weights import list_shipped, load_model, read_meta, save_model

__all__ = [
    "CompactNet",
    "ModelConfig",
    "UPathNet",
    "build_model",
    "count_parameters",
    "from_transpath",
    "list_shipped",
    "load_model",
    "make_input",
    "predict_cf",
    "read_meta",
    "save_model",
]
