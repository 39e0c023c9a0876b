"""The workaround for distributed's heartbeat noise at shutdown (``orchestration.dask_quiet``, dask/distributed#7105).

A real local cluster in a fresh process: a worker's ERROR line reaches the command's standard error before
``quiet_workers`` and not after, also from a worker that joins later (a restarted one).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from orchestration import dask_quiet

SCRIPT = textwrap.dedent("""
    import logging, sys
    from dask.distributed import Client, LocalCluster
    from orchestration.dask_quiet import quiet_workers

    def probe(text):
        logging.getLogger("distributed.worker").error(text)
        return logging.getLogger("distributed.worker").getEffectiveLevel()

    if __name__ == "__main__":
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
        client.run(probe, "probe-before-quiet")
        quiet_workers(client)
        levels = list(client.run(probe, "probe-after-quiet").values())
        client.restart()
        levels += list(client.run(probe, "probe-after-restart").values())
        print("levels", *levels, file=sys.stderr, flush=True)
        client.close()
        cluster.close()
""")


def test_quiet_workers_keeps_worker_errors_off_stderr_while_the_defect_is_installed(tmp_path) -> None:
    assert dask_quiet.quiet_needed(), "a distributed beyond the defective one: check dask/distributed#7105 again"
    script = tmp_path / "quiet.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "probe-before-quiet" in proc.stderr  # the probe is seen when nothing silences it
    assert "probe-after-quiet" not in proc.stderr and "probe-after-restart" not in proc.stderr, proc.stderr
    assert "levels 50 50" in proc.stderr, proc.stderr  # logging.CRITICAL in the worker, then in its successor


@pytest.mark.parametrize(("version", "needed"), [((2026, 11, 0), True), ((2025, 3, 1), True),
                                                 ((2026, 12, 0), False), (None, False)])
def test_the_workaround_is_gated_on_distributed_version(monkeypatch: pytest.MonkeyPatch,
                                                        version: tuple[int, ...] | None, needed: bool) -> None:
    monkeypatch.setattr(dask_quiet, "_distributed_version", lambda: version)
    assert dask_quiet.quiet_needed() is needed

    registered: list[object] = []

    class Client:
        def register_plugin(self, plugin: object) -> None:
            registered.append(plugin)

    dask_quiet.quiet_workers(Client())
    assert [type(p) for p in registered] == ([dask_quiet.QuietWorkerLogs] if needed else [])
