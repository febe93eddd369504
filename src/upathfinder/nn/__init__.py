"""Neural parts of upathfinder (torch only from here): backbone, weights I/O, inference, training.

The names below load on first use, so importing a torch-free module of this package (``nn.config``,
``nn.train_config``, which the command line's option parser reads) does not load torch.

Example:
    >>> from upathfinder.nn import load_model
    >>> load_model("transpath").config.stages
    3
"""

_LAZY = {
    "CompactNet": "upathfinder.nn.compact",
    "make_input": "upathfinder.nn.infer",
    "predict_cf": "upathfinder.nn.infer",
    "ModelConfig": "upathfinder.nn.config",
    "UPathNet": "upathfinder.nn.model",
    "count_parameters": "upathfinder.nn.model",
    "from_transpath": "upathfinder.nn.model",
    "build_model": "upathfinder.nn.nets",
    "list_shipped": "upathfinder.nn.weights",
    "load_model": "upathfinder.nn.weights",
    "read_meta": "upathfinder.nn.weights",
    "save_model": "upathfinder.nn.weights",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'upathfinder.nn' has no attribute {name!r}")
