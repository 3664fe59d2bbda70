import numpy as np
import pytest

from halo_vrp import HaloError
from halo_vrp.edge_weights import TRIANGLES, coordinate_costs, embed, unpack_matrix

# burma14 (TSPLIB), GEO: its optimal tour is 3323 long
BURMA14 = np.array(
    [
        [16.47, 96.10], [16.47, 94.44], [20.09, 92.54], [22.39, 93.37], [25.23, 97.24],
        [22.00, 96.05], [20.47, 97.02], [17.20, 96.29], [16.30, 97.38], [14.05, 98.12],
        [16.53, 97.38], [21.52, 95.59], [19.41, 97.13], [20.09, 94.55],
    ]
)  # fmt: skip
BURMA14_TOUR = np.array([1, 2, 14, 3, 4, 5, 6, 12, 7, 13, 8, 11, 9, 10]) - 1


def test_geo_gives_burma14_its_optimal_tour_length():
    d = coordinate_costs("GEO", BURMA14)
    assert d[BURMA14_TOUR, np.roll(BURMA14_TOUR, -1)].sum() == 3323


@pytest.mark.parametrize(
    "kind, expected",
    [
        # (0, 0) to (3, 4.2): Euclidean 5.161..., |dx| + |dy| = 7.2, max(|dx|, |dy|) = 4.2
        ("EUC_2D", 5.0),
        ("CEIL_2D", 6.0),
        ("FLOOR_2D", 5.0),
        ("EXACT_2D", 5161.0),
        ("MAN_2D", 7.0),
        ("MAX_2D", 4.0),
        # sqrt(27.64 / 10) = 1.66..., nint 2 >= 1.66: 2
        ("ATT", 2.0),
    ],
)
def test_coordinate_types_follow_their_definitions(kind, expected):
    xy = np.array([[0.0, 0.0], [3.0, 4.2]])
    d = coordinate_costs(kind, xy, tsplib_rounding=True)
    assert d[0, 1] == d[1, 0] == expected
    assert d[0, 0] == 0


def test_att_rounds_up_when_nint_falls_short():
    # sqrt(100 / 10) = 3.162..., nint 3 < 3.162: 4
    assert coordinate_costs("ATT", np.array([[0.0, 0.0], [10.0, 0.0]]))[0, 1] == 4


def test_ceil_of_an_exact_integer_distance_stays_put():
    # a 3-4-5 triangle far from the origin: a Gram-matrix formula can land just above 5
    xy = np.array([[1e4 + 0.0, 1e4 + 0.0], [1e4 + 3.0, 1e4 + 4.0]])
    assert coordinate_costs("CEIL_2D", xy)[0, 1] == 5


def test_euc_2d_is_float_unless_rounded():
    xy = np.array([[0.0, 0.0], [1.0, 1.0]])
    assert coordinate_costs("EUC_2D", xy) is None  # the Euclidean path, no matrix
    assert coordinate_costs("EUC_2D", xy, tsplib_rounding=True)[0, 1] == 1.0


@pytest.mark.parametrize("kind", ["EUC_3D", "MAN_3D", "MAX_3D", "XRAY1", "XRAY2", "SPECIAL"])
def test_unsupported_types_are_refused(kind):
    with pytest.raises(HaloError, match=f"EDGE_WEIGHT_TYPE {kind}"):
        coordinate_costs(kind, np.zeros((2, 2)))


def test_unknown_type_is_refused():
    with pytest.raises(HaloError, match="unknown EDGE_WEIGHT_TYPE 'MOON'"):
        coordinate_costs("MOON", np.zeros((2, 2)))


def _stream(full: np.ndarray, fmt: str) -> np.ndarray:
    """The values of ``full`` in the order TSPLIB's layout ``fmt`` lists them (by definition:
    rows of a triangle, or columns, which for a symmetric matrix are the other triangle)."""
    n = len(full)
    if fmt == "FULL_MATRIX":
        return full.reshape(-1)
    diag = "DIAG" in fmt
    cells = []
    for a in range(n):
        for b in range(n):
            if fmt.endswith("_ROW"):
                i, j = a, b
            else:
                i, j = b, a  # column by column
            upper = j > i or (diag and j == i)
            lower = j < i or (diag and j == i)
            if (fmt.startswith("UPPER") and upper) or (fmt.startswith("LOWER") and lower):
                cells.append(full[i, j])
    return np.array(cells)


@pytest.mark.parametrize("fmt", ["FULL_MATRIX", *TRIANGLES])
def test_every_matrix_layout_unpacks(fmt):
    rng = np.random.default_rng(0)
    full = rng.integers(1, 100, (5, 5)).astype(float)
    full = full + full.T
    np.fill_diagonal(full, 0)
    np.testing.assert_array_equal(unpack_matrix(fmt, _stream(full, fmt), 5), full)


def test_wrong_value_count_is_one_clear_error():
    with pytest.raises(HaloError, match="holds 5 values; LOWER_ROW of 4 nodes needs 6"):
        unpack_matrix("LOWER_ROW", np.ones(5), 4)
    with pytest.raises(HaloError, match="unknown EDGE_WEIGHT_FORMAT"):
        unpack_matrix("FUNCTION", np.ones(6), 4)


def test_embedding_recovers_euclidean_distances():
    xy = np.random.default_rng(1).random((12, 2))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    pos = embed(d)
    np.testing.assert_allclose(np.linalg.norm(pos[:, None] - pos[None], axis=-1), d, atol=1e-9)
