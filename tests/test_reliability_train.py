"""Training with DataLoader workers stops cleanly: SIGTERM checkpoints and every worker exits; after a SIGKILL of
the trainer the workers notice and exit; a run that fails during set-up leaves no half-filled output folder."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

import upathfinder.nn.train as T
from test_reliability import GONE_BOUND, LINUX, _all_gone, _command, _descendants, _stderr, _wait
from upathfinder.errors import UPathError

pytestmark = pytest.mark.skipif(not LINUX, reason="process checks read /proc (Linux)")

TRAIN = ["train", "--size", "16", "--stages", "1", "--hidden", "32", "--attn-blocks", "1", "--samples", "4096",
         "--epochs", "50", "--batch-size", "4", "--val-samples", "4", "--eval-tasks", "0", "--device", "cpu",
         "--no-progress", "--log-every", "1", "--threads", "1", "--workers", "2", "--no-bf16", "--out"]


def _training(out: Path) -> bool:
    m = out / "metrics.jsonl"
    return m.exists() and '"train"' in m.read_text()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killed_training_leaves_no_dataloader_worker(tmp_path, sig):
    out = tmp_path / "run"
    with _command([*TRAIN, str(out)], tmp_path) as (p, seen):
        assert _wait(lambda: _training(out) or p.poll() is not None, 240, every=0.2), _stderr(tmp_path)[-800:]
        assert p.poll() is None, _stderr(tmp_path)[-800:]
        seen.update(_descendants(p.pid))
        assert len(seen) >= 2, f"expected 2 DataLoader workers, saw {seen}"
        p.send_signal(sig)
        rc = p.wait(timeout=120)
        assert _wait(lambda: _all_gone(seen), GONE_BOUND), f"still alive after {sig!r}: {seen}"
    if sig == signal.SIGTERM:  # the loop's own handler: checkpoint + weights, exit 0, no traceback
        assert rc == 0, _stderr(tmp_path)[-800:]
        assert "Traceback" not in _stderr(tmp_path)
        summary = json.loads((tmp_path / "stdout.txt").read_text().strip().splitlines()[-1])
        assert summary["stop"] == "signal" and (out / T.CHECKPOINT).exists()
    else:
        assert rc == -signal.SIGKILL


def test_failed_setup_leaves_no_output_folder(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(UPathError):
        T.train(T.TrainConfig(out=str(out), size=16, hidden=32, stages=1, attn_blocks=1, samples=8, epochs=1,
                              batch_size=4, val_samples=4, eval_tasks=0, device="cpu", progress=False,
                              bf16=False, warm_start=str(tmp_path / "missing.safetensors")))
    assert not out.exists()
    keep = tmp_path / "existing"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    with pytest.raises(UPathError):
        T.train(T.TrainConfig(out=str(keep), size=16, hidden=32, stages=1, attn_blocks=1, samples=8, epochs=1,
                              batch_size=4, val_samples=4, eval_tasks=0, device="cpu", progress=False,
                              bf16=False, warm_start=str(tmp_path / "missing.safetensors")))
    assert sorted(p.name for p in keep.iterdir()) == ["notes.txt"]  # a folder we did not create is left alone
