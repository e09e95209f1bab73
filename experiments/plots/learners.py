"""How the figures name, order and colour a sweep's series, one place for every figure.

A series is a label as valverl writes it (study/guide_comparison.cpp, experiment_label: the
config's `label`, else the agent's type with its base learner, as pag_sac), printed as the
tables print it (study/report.cpp, display_label). The paper's agents keep the paper's colours
(TD3 orange, PI-RL blue); every learner of the framework has its own, the same in every figure.
"""
import matplotlib.pyplot as plt

ORDER = ["pi", "td3", "sac", "crossq", "pirl", "pirl_assured", "pag_sac", "pag_td3", "pag", "oracle"]
COLORS = {"pi": "tab:gray", "td3": "tab:orange", "sac": "tab:olive", "crossq": "tab:purple",
          "pirl": "tab:blue", "pirl_assured": "tab:cyan", "pag_sac": "tab:red", "pag_td3": "tab:brown",
          "pag": "tab:pink", "oracle": "tab:green", "guide": "tab:gray"}
LABELS = {"pi": "PI", "td3": "TD3", "pirl": "PI-RL", "sac": "SAC", "pag": "PAG", "pag_sac": "PAG (SAC)",
          "pag_td3": "PAG (TD3)", "oracle": "oracle (MPC)", "guide": "PI"}
_SPARE = [c for c in plt.rcParams["axes.prop_cycle"].by_key()["color"]] + ["black", "gold", "navy"]


def label(series):
    return LABELS.get(series, series)


def color(series):
    """A series not listed gets the next spare colour in the order it is first asked for; figures
    ask in series_order, so the same sweep gets the same colours in every figure."""
    if series not in COLORS:
        used = set(COLORS.values())
        COLORS[series] = next((c for c in _SPARE if c not in used), "black")
    return COLORS[series]


def series_order(names):
    """The listed series first, in ORDER, then every other of the sweep by name."""
    names = set(names)
    return [a for a in ORDER if a in names] + sorted(names - set(ORDER))
