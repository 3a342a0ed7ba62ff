"""PRISM explicit and DRN exports: parsed back exactly, and Storm reads the DRN to the same answer."""

import numpy as np
import pytest
import scipy.sparse as sp

import automata
from tests.grid_policies import Toward, grid_model
from tlkit import parse
from verify import storm
from verify.chain import ProductChain, induced_chain
from verify.export import export_drn, export_prism, read_drn, read_prism
from verify.reach import bounded_reachability


@pytest.fixture(scope="module")
def chain():
    fsa = automata.translate("F a & F b")
    model = grid_model(4, 3, [0, 3], {"a": (11,), "b": (8,)}, {"a": (0,), "b": (1,)}, slip=0.3, horizon=8, fsa=fsa,
                       spec=parse("F a & F b"))
    return induced_chain(model, Toward(4, [11, 8]))


def test_prism_round_trip_is_exact(chain, tmp_path):
    paths = export_prism(chain, tmp_path, 8)
    assert sorted(p.name for p in paths) == ["product.lab", "product.props", "product.sta", "product.tra"]
    back = read_prism(tmp_path)
    assert (back.matrix != chain.matrix).nnz == 0  # every float64 read back bit for bit
    assert back.labels["init"].tolist() == [chain.initial]
    assert back.labels["accept"].tolist() == np.flatnonzero(chain.accepting).tolist()
    tra = (tmp_path / "product.tra").read_text()
    assert tra.splitlines()[0] == f"{chain.n_states} {chain.n_transitions}"
    assert "np.float64" not in tra
    lab = (tmp_path / "product.lab").read_text().splitlines()
    assert lab[0] == '0="init" 1="accept"' and lab[1] == "0: 0"
    sta = (tmp_path / "product.sta").read_text().splitlines()
    assert sta[0] == "(a0,a1,q)" and sta[1] == f"0:({chain.cells[0, 0]},{chain.cells[0, 1]},{chain.automaton[0]})"
    assert (tmp_path / "product.props").read_text().strip() == 'P=? [ F<=8 "accept" ]'


def test_drn_round_trip_and_storm(chain, tmp_path):
    path = export_drn(chain, tmp_path / "product.drn", comment="a test\nof comments")
    text = path.read_text()
    assert text.startswith("// a test\n// of comments\n@type: DTMC") and "np.float64" not in text
    back = read_drn(path)
    assert (back.matrix != chain.matrix).nnz == 0
    assert back.labels["accept"].tolist() == np.flatnonzero(chain.accepting).tolist()
    import stormpy

    model = stormpy.build_model_from_drn(str(path))
    assert model.nr_states == chain.n_states and model.nr_transitions == chain.n_transitions
    prop = stormpy.parse_properties('P=? [ F<=8 "accept" ]')[0]
    theirs = stormpy.model_checking(model, prop, environment=storm.environment()).get_value(chain.initial)
    ours = bounded_reachability(chain.matrix, chain.accepting, 8, initial=chain.initial).probability
    assert abs(theirs - ours) <= 1e-12


def test_full_precision_numbers():
    # probabilities whose shortest repr needs 17 digits survive both formats
    values = np.array([0.1, 1 / 3, 2 / 3 - 1e-17, np.nextafter(0.5, 0)])
    rows = np.array([0, 0, 1, 1])
    cols = np.array([0, 1, 0, 1])
    m = sp.csr_matrix((np.r_[values[:2] / values[:2].sum(), values[2:] / values[2:].sum()], (rows, cols)), shape=(2, 2))
    chain = ProductChain(m, np.array([[0], [1]]), np.array([0, 1]), np.array([False, True]), np.array([False, False]))
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        export_prism(chain, folder, 3)
        export_drn(chain, Path(folder) / "p.drn")
        for back in (read_prism(folder), read_drn(Path(folder) / "p.drn")):
            assert np.array_equal(back.matrix.toarray(), m.toarray())
