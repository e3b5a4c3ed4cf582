"""Paired tests and multiplicity control (hexplan.stats), checked against published and scipy values."""

import pytest

from hexplan.stats import holm, mcnemar_exact, paired_proportions


def pairs(both, only_first, only_second, neither):
    first = [True] * both + [True] * only_first + [False] * only_second + [False] * neither
    second = [True] * both + [False] * only_first + [True] * only_second + [False] * neither
    return first, second


def test_mcnemar_exact_is_the_binomial_tail_of_the_discordant_pairs():
    # 1 pair for the first, 11 for the second: P(X <= 1 | Bin(12, 1/2)) = 13 / 4096
    assert mcnemar_exact(1, 11, "less") == pytest.approx(13 / 4096)
    assert mcnemar_exact(11, 1, "greater") == pytest.approx(13 / 4096)
    assert mcnemar_exact(1, 11) == pytest.approx(26 / 4096)
    assert mcnemar_exact(11, 1, "less") > 0.99
    assert mcnemar_exact(0, 0) == 1.0
    with pytest.raises(ValueError):
        mcnemar_exact(1, 2, "worse")


def test_holm_multiplies_by_rank_keeps_order_and_caps():
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.01]) == pytest.approx([0.5, 0.02])
    assert holm([0.5, 0.9]) == [1.0, 1.0]
    assert holm([0.2] * 10) == [1.0] * 10
    assert holm([]) == []
    # one small p among sixty: Holm multiplies it by 60
    assert holm([0.003] + [0.5] * 59)[0] == pytest.approx(0.18)


def test_paired_interval_is_newcombes_method_10():
    # Cavo et al. 2012 in Fagerland, Lydersen & Laake (2017), ch. 8: 59, 6, 16, 80 pairs;
    # the Newcombe square-and-add interval of p1 - p2 is -0.0621 [-0.1186, -0.0046]
    got = paired_proportions(*pairs(59, 6, 16, 80))
    assert got["difference"] == pytest.approx(0.0621, abs=5e-5)  # second minus first
    assert (-got["high"], -got["low"]) == pytest.approx((-0.1186, -0.0046), abs=5e-5)
    assert got["p"] == pytest.approx(mcnemar_exact(6, 16))
    assert (got["only_first"], got["only_second"], got["pairs"]) == (6, 16, 161)


def test_paired_interval_is_no_point_when_every_pair_agrees():
    got = paired_proportions(*pairs(100, 0, 0, 0))
    assert got["difference"] == 0.0 and got["p"] == 1.0
    assert got["low"] < -0.03 and got["high"] > 0.03  # not the zero-width "± 0.000" of mean ± z·sd
    with pytest.raises(ValueError):
        paired_proportions([True], [True, False])
