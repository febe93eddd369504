"""Inference backends for the cf network: ``torch`` (fp32 eager), ``torch-bf16`` (bf16 autocast),
``onnxruntime`` (fp32, the exported graph), and ``auto``.

``auto`` resolves to the backend measured fastest on this kind of CPU among those whose planning metrics stay
within 0.5 points of fp32 torch on a fixed UPF-64 subset (``docs/benchmarks.md``, section "Inference
backends"; ``benchmarks/bench_infer.py`` measures it). The CPU kind is read from ``/proc/cpuinfo`` at run time;
a kind nobody measured gets ``torch``, today's fp32 behaviour. On CUDA ``auto`` is ``torch``. The environment
variable ``UPATHFINDER_BACKEND`` (a backend name) overrides what ``auto`` means, machine-wide.

An onnxruntime session is built once per model and thread count (and rebuilt when the weights change), so a
planner pays the ONNX export or session set-up once. The exported graph is cached on disk under
``cache_dir()/onnx/`` keyed by a hash of the tensors and the torch / upathfinder versions (an export takes
~15 s on 2 cores; a session from the cached file, well under a second).

Example:
    >>> resolve_backend("torch")
    'torch'
    >>> resolve_backend("auto") in BACKENDS
    True
"""

from __future__ import annotations

import hashlib
import os
import sys
import weakref
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from upathfinder.errors import InputError

__all__ = ["BACKENDS", "AUTO_BY_CPU", "cpu_kind", "resolve_backend", "get_runner", "onnxruntime_available",
           "describe_backend", "onnx_model_bytes"]

BACKENDS = ("auto", "torch", "torch-bf16", "onnxruntime")

# Fastest backend per CPU kind whose planning metrics held (within 0.5 points of fp32 torch on UPF-64, 20
# tasks per topology): measured by benchmarks/bench_infer.py and `upathfinder eval`, see docs/benchmarks.md.
# On AMX CPUs torch-bf16 is the fastest, and within 0.5 points for the shipped default model, but not for
# TransPath's weights (optimal found -1.0, expansions -3.3 points): `auto` must hold for any weights, so it is
# onnxruntime (fp32, ~1e-6 from torch), and bf16 stays opt-in.
# Kinds without an entry were not measured and keep fp32 torch. AVX2-only CPUs: bf16 is emulated there
# (6-12x slower than fp32, measured on the project's AMD EPYC), so bf16 never wins without native support.
AUTO_BY_CPU = {"amx": "onnxruntime"}


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cpu_kind(flags: set[str] | None = None) -> str:
    """The CPU's kind for backend choice: ``amx``, ``avx512-bf16``, ``avx512``, ``avx2`` or ``generic``.

    Args:
        flags: CPU flags as in ``/proc/cpuinfo`` (default: this machine's).

    Example:
        >>> cpu_kind({"avx2", "avx512f", "avx512_bf16", "amx_bf16"}), cpu_kind({"avx2"}), cpu_kind(set())
        ('amx', 'avx2', 'generic')
    """
    f = _cpu_flags() if flags is None else set(flags)
    if "amx_bf16" in f:
        return "amx"
    if "avx512_bf16" in f:
        return "avx512-bf16"
    if "avx512f" in f:
        return "avx512"
    if "avx2" in f:
        return "avx2"
    return "generic"


def onnxruntime_available() -> bool:
    """Whether onnxruntime and the exporter's packages (onnx, onnxscript) import.

    Example:
        >>> onnxruntime_available() in (True, False)
        True
    """
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_backend(backend: str = "auto", device: str | torch.device = "cpu") -> str:
    """The concrete backend ``backend`` means on ``device`` (``auto`` resolved; names checked).

    Raises:
        InputError: unknown name; ``onnxruntime`` on a CUDA device or without the onnx extra installed.

    Example:
        >>> resolve_backend("torch-bf16")
        'torch-bf16'
        >>> resolve_backend("tensorflow")
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: unknown backend 'tensorflow' (expected auto | torch | torch-bf16 | onnxruntime)
    """
    name = str(backend).strip().lower()
    if name not in BACKENDS:
        raise InputError(f"unknown backend {backend!r} (expected {' | '.join(BACKENDS)})")
    cuda = torch.device(device).type == "cuda"
    if name == "auto":
        pinned = os.environ.get("UPATHFINDER_BACKEND", "").strip().lower()
        if pinned not in ("", "auto"):
            if pinned not in BACKENDS:
                raise InputError(f"UPATHFINDER_BACKEND={pinned!r} is not a backend (expected "
                                 f"{' | '.join(BACKENDS)})")
            return resolve_backend(pinned, device)
        if cuda:
            return "torch"
        name = AUTO_BY_CPU.get(cpu_kind(), "torch")
        if name == "onnxruntime" and not onnxruntime_available():
            return "torch"
        return name
    if name == "onnxruntime":
        if cuda:
            raise InputError("backend 'onnxruntime' runs on the CPU only (use --device cpu, or backend torch)")
        if not onnxruntime_available():
            raise InputError("backend 'onnxruntime' needs the onnx extra: pip install -e '.[onnx]'")
    return name


def describe_backend(backend: str = "auto", device: str | torch.device = "cpu") -> str:
    """A short label: the concrete backend, ``(auto)`` when chosen automatically, and the CPU kind.

    Example:
        >>> describe_backend("torch")
        'torch'
    """
    concrete = resolve_backend(backend, device)
    if str(backend).strip().lower() == "auto":
        if os.environ.get("UPATHFINDER_BACKEND", "").strip().lower() not in ("", "auto"):
            return f"{concrete} (auto, set by UPATHFINDER_BACKEND)"
        where = "cuda" if torch.device(device).type == "cuda" else f"{cpu_kind()} CPU"
        return f"{concrete} (auto on {where})"
    return concrete


# --------------------------------------------------------------------------------------------- runners

Runner = Callable[[np.ndarray], np.ndarray]


class _FP32Head(torch.nn.Module):
    """Runs a wrapped layer in fp32 inside a bf16 autocast region."""

    def __init__(self, layer: torch.nn.Module):
        super().__init__()
        self.layer = layer

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, enabled=False):
            return self.layer(x.float())


_BF16_VIEWS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _bf16_view(model):
    """``model`` with its output convolution in fp32, sharing every parameter (no copy of the weights).

    cf = (tanh(z) + 1) / 2 near 1 is where A*'s order is decided; a bf16 z (8 mantissa bits) quantises cf in
    steps of ~0.004 there, so the last 64 -> 1 convolution (0.1% of the FLOPs) stays in fp32.
    """
    view = _BF16_VIEWS.get(model)
    if view is None:
        import copy

        view = copy.copy(model)
        view._modules = dict(model._modules)
        dec = copy.copy(model.decoder)
        dec._modules = dict(model.decoder._modules)
        dec._modules["conv_out"] = _FP32Head(model.decoder.conv_out)
        view._modules["decoder"] = dec
        _BF16_VIEWS[model] = view
    return view


def _torch_runner(model, device: torch.device, bf16: bool) -> Runner:
    from upathfinder.nn.device import autocast_context

    model.eval()
    model.to(device, memory_format=torch.channels_last)
    net = _bf16_view(model) if bf16 else model

    def run(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode(), autocast_context(device, bf16):
            xb = torch.from_numpy(x).to(device, non_blocking=True).contiguous(memory_format=torch.channels_last)
            return net(xb)[:, 0].float().cpu().numpy()

    return run


def _onnx_cache_path(model) -> Path:
    from upathfinder.nn.export import GRAPH_VERSION, OPSET
    from upathfinder.nn.weights import _code_version
    from upathfinder.suites import cache_dir

    # Keyed by the tensors themselves (a few ms for 4 MB), not by the sidecar's sha: a model trained or edited
    # in place after loading must never get a graph of its old weights.
    h = hashlib.sha256(f"{torch.__version__}|{_code_version()}|{OPSET}|{GRAPH_VERSION}|"
                       f"{model.config.to_dict()}".encode())
    for k, v in model.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    name = (getattr(model, "meta", None) or {}).get("name", "model")
    return cache_dir() / "onnx" / f"{name}-{h.hexdigest()[:20]}.onnx"


def onnx_model_bytes(model) -> bytes:
    """The exported graph of ``model``, from the disk cache (``cache_dir()/onnx``) or exported now and cached.

    Example:
        >>> from upathfinder.nn.weights import load_model
        >>> onnx_model_bytes(load_model("transpath"))[:2]  # doctest: +SKIP
        b'\\x08\\t'
    """
    from upathfinder.io.atomic import atomic_write_bytes
    from upathfinder.nn.export import onnx_bytes

    path = _onnx_cache_path(model)
    if path.exists():
        return path.read_bytes()
    # Seconds of work the first time only: say so rather than look hung.
    print(f"upathfinder: exporting the network to ONNX for onnxruntime (once; cached in {path.parent})",
          file=sys.stderr, flush=True)
    data = onnx_bytes(model)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, data)
    except OSError:
        pass  # a read-only cache only costs the next process another export
    return data


def _ort_runner(model, threads: int) -> Runner:
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    sess = ort.InferenceSession(onnx_model_bytes(model), so, providers=["CPUExecutionProvider"])

    def run(x: np.ndarray) -> np.ndarray:
        return sess.run(["cf"], {"map": np.ascontiguousarray(x, dtype=np.float32)})[0][:, 0]

    return run


def _weights_version(model) -> int:
    # Tensor version counters move on every in-place update (an optimizer step, load_state_dict), so a session
    # exported from older weights is never reused.
    return sum(t._version for t in model.state_dict(keep_vars=True).values())


_SESSIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def get_runner(model, backend: str = "auto", device: str | torch.device = "cpu") -> Runner:
    """A function ``x (N, C, H, W) float32 -> cf (N, H, W) float32`` (raw, unclamped) for ``backend``.

    onnxruntime sessions are kept per (model, torch threads) while the model's weights are unchanged.

    Example:
        >>> from upathfinder.nn.model import ModelConfig, UPathNet
        >>> net = UPathNet(ModelConfig(hidden=32, stages=1, attn_blocks=1))
        >>> get_runner(net, "torch")(np.zeros((1, 2, 16, 16), np.float32)).shape
        (1, 16, 16)
    """
    from upathfinder.nn.device import resolve_device

    dev = resolve_device(device)
    name = resolve_backend(backend, dev)
    if name != "onnxruntime":
        return _torch_runner(model, dev, name == "torch-bf16")
    threads = torch.get_num_threads()
    key = (threads, _weights_version(model))
    per_model = _SESSIONS.setdefault(model, {})
    run = per_model.get(key)
    if run is None:
        per_model.clear()
        run = per_model[key] = _ort_runner(model, threads)
    return run
