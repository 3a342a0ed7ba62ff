"""``tlkit.jit.load_or_compile``: a cached kernel loads without numba's lowering library; a cache
miss compiles and caches as ``Dispatcher.compile`` does; either way the kernel computes what numba compiles.

Each step runs in a new process (numba's cache is read once per process), on a small kernel of its own in a
temporary folder with its own numba cache, so nothing here depends on the shipped kernels' cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

KERNEL = '''
import numpy as np
from numba import njit, prange

@njit(cache=True, parallel=True, nogil=True)
def fill(out, scale):
    for i in prange(out.shape[0]):
        out[i] = np.sqrt(i * scale) + np.empty(2).size
'''

LOAD = '''
import json, sys
import numpy as np
from kernel_under_test import fill
from tlkit.jit import load_or_compile

out = np.zeros(5)
load_or_compile(fill, (fill.typeof_pyval(out), fill.typeof_pyval(2.0)))
fill(out, 2.0)
print(json.dumps({"values": out.tolist(), "hits": sum(fill.stats.cache_hits.values()),
                  "misses": sum(fill.stats.cache_misses.values()), "overloads": len(fill.overloads),
                  "lowering_library": "numba.np.arraymath" in sys.modules}))
'''

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = [2.0 + (i * 2.0) ** 0.5 for i in range(5)]


def _load(folder: Path) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "cache"),
           "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)])}
    child = subprocess.run([sys.executable, "-P", "-c", LOAD], cwd=folder, env=env, capture_output=True, text=True,
                           check=True)
    return json.loads(child.stdout)


def test_a_miss_compiles_and_caches_and_a_hit_loads_without_the_lowering_library(tmp_path):
    (tmp_path / "kernel_under_test.py").write_text(KERNEL)
    first = _load(tmp_path)
    assert (first["misses"], first["hits"], first["overloads"]) == (1, 0, 1)
    assert first["lowering_library"]  # compiling needs all of it
    assert first["values"] == EXPECTED
    second = _load(tmp_path)
    assert (second["misses"], second["hits"], second["overloads"]) == (0, 1, 1)
    assert not second["lowering_library"]
    assert second["values"] == EXPECTED


def test_a_compilation_after_a_load_gets_numbas_whole_target(tmp_path):
    """A second signature of the same kernel after a cached load compiles (the refresh is numba's own again)."""
    (tmp_path / "kernel_under_test.py").write_text(KERNEL)
    _load(tmp_path)
    script = LOAD + '''
fill(np.zeros(3), 1)  # an int scale: a signature the cache does not hold, compiled by numba's own path
print(json.dumps({"overloads": len(fill.overloads), "lowering_library": "numba.np.arraymath" in sys.modules}))
'''
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    child = subprocess.run([sys.executable, "-P", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                           text=True, check=True)
    loaded, compiled = (json.loads(line) for line in child.stdout.splitlines())
    assert loaded["overloads"] == 1 and not loaded["lowering_library"]
    assert compiled["overloads"] == 2 and compiled["lowering_library"]


TRAIN = '''
import json, sys
from automata.translation import translate
from learners.model.game import make_game
from learners.model.scenario import load_scenario
from learners.qlearning.semi import SemiDecentralizedQ

# a minimized product of 2,048 states over 11 propositions, numbered by the compiled search (a small one,
# as paper's, is numbered from its rows)
large = translate(" & ".join(f"F p{i}" for i in range(11)), isolate="never")
game = make_game(load_scenario("paper"))
result = SemiDecentralizedQ(game).train(seeds=[0], episodes=5)
print(json.dumps({"episodes": int(result.episode_steps.shape[1]), "states": len(large.states),
                  "numbered_by_the_kernel": "automata.order_kernel" in sys.modules,
                  "lowering_library": "numba.np.arraymath" in sys.modules, "scipy": "scipy.linalg" in sys.modules,
                  "array_implementation": "numba.np.arrayobj" in sys.modules}))
'''


def test_the_shipped_kernels_load_from_the_cache_without_numbas_compiler(tmp_path):
    """Every compiled kernel on ``tlkit train``'s path (the product's numbering, the learner's kernel) loads
    through :func:`tlkit.jit.load_or_compile` and needs none of numba's implementations of numpy functions:
    once the shipped kernels' cache is warm (the first process, which compiles if no test did), a process
    never imports the lowering library nor SciPy's linear algebra, nor numba's array implementation (the
    kernels allocate nothing: :func:`automata.order_kernel.product_bfs` and
    :func:`learners.qlearning.kernels.workspace` make their arrays)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [json.loads(subprocess.run([sys.executable, "-P", "-c", TRAIN], cwd=tmp_path, env=env, capture_output=True,
                                      text=True, check=True).stdout) for _ in range(2)]
    assert runs[0]["episodes"] == runs[1]["episodes"] == 5
    assert runs[1]["states"] == 2048 and runs[1]["numbered_by_the_kernel"]
    assert not runs[1]["lowering_library"] and not runs[1]["scipy"] and not runs[1]["array_implementation"]
