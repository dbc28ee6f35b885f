"""The local Dask cluster's workers are single-threaded, whatever their parent's main module
imports first (a real LocalCluster on 127.0.0.1, started from a real script)."""

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import numba  # the main module imports numba before any worker exists, as the
    import hopperlab.kernels.batch  # hopperlab console script does through the command line

    def threads():
        import os
        import numba
        return os.environ.get("NUMBA_NUM_THREADS"), numba.get_num_threads()

    if __name__ == "__main__":
        from hopperlab.util.cluster import local_cluster

        cluster, client = local_cluster(1)
        try:
            print(list(client.run(threads).values())[0])
        finally:
            client.close()
            cluster.close()
""")


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: numba runs one thread anyway")
def test_workers_run_numba_on_one_thread_when_the_main_module_imports_it(tmp_path):
    # route: the worker's own numba, asked in the worker. Dask applies a cluster's env= only
    # after a worker has imported its parent's main module, too late for numba's thread count
    script = tmp_path / "main_imports_numba.py"
    script.write_text(SCRIPT)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=300, env=env, cwd=tmp_path)  # guard against a hang
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "('1', 1)"
