#!/usr/bin/python3
"""Hyperparameter search over valverl training runs with Optuna (the driver of `valverl tune-hp`).

`valverl tune-hp SEARCH.yaml` validates the search file against the experiment's own config
schema, writes the resolved search (every default filled in, paths absolute) as JSON and execs
this script on it; run it directly only on such a file. Conventions follow the RL Zoo
(rl_zoo3/exp_manager.py: TPE sampler, median pruner on intermediate evaluations, RDB storage
shared by several workers) and CleanRL's tuner (cleanrl_utils/tuner.py: the objective is a
named metric of the runs, averaged over several seeds).

One trial, top to bottom:
    params  <- the sampler's suggestion for every `params` key
    write the experiment with the study's `set` and the params applied: trial_NNNN/experiment.yaml
    for each chunk end E = chunk, 2 chunk, ..., episodes:
        for each seed: valverl train trial_NNNN/experiment.yaml --seed S --episodes E --out DIR
                       (after the first chunk with --resume: the run continues bit for bit)
        value <- mean over seeds of the metric at the run's last evaluation (its `eval` table)
        report value at step E; stop the trial if the pruner says so
    return the mean over seeds of the metric over the last `last` evaluations

Chunks, not a reader polling the growing HDF5 file: HDF5 gives no consistent view of a file
another process is writing, while a run that stopped at a checkpoint is complete and readable.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import threading

try:
    import h5py
    import optuna
    import yaml
except ImportError as e:
    sys.exit(f"tune-hp: {e.name} is missing: apt-get install -y python3-optuna python3-h5py "
             "python3-yaml")

print_lock = threading.Lock()


class Loader(yaml.SafeLoader):
    """YAML 1.2 numbers, as valverl's yaml-cpp reads them: PyYAML alone takes 1e-5 for a string."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    __import__("re").compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"), list("-+0123456789."))


def yaml_value(text):
    return yaml.load(text, Loader=Loader)


def log(msg):
    with print_lock:
        print(msg, flush=True)


def suggest(trial, p):
    """One parameter from its spec (types as in the RL Zoo's samplers)."""
    if p["type"] == "float":
        return trial.suggest_float(p["key"], p["low"], p["high"], log=p["log"])
    if p["type"] == "int":
        return trial.suggest_int(p["key"], p["low"], p["high"], step=p["step"], log=p["log"])
    return trial.suggest_categorical(p["key"], p["choices"])


def eval_table(run_dir, metric):
    with h5py.File(os.path.join(run_dir, "run.h5"), "r") as f:
        t = f["tables/eval"]
        return list(t["episode"][:]), list(t[metric][:])


def trial_experiment(spec, params, path):
    """The experiment with the study's and the trial's key=value overrides applied, written to
    `path`: the trial's directory then holds the experiment it trained, to rerun as it is.
    Values are YAML, as --set reads them."""
    with open(spec["experiment"]) as f:
        root = yaml.load(f, Loader=Loader)
    # The copy lives in the trial's directory: a `base:` (relative to the experiment) must
    # still name the same file from there.
    if isinstance(root.get("base"), str):
        root["base"] = os.path.join(os.path.dirname(os.path.abspath(spec["experiment"])),
                                    root["base"])
    # Categorical choices arrive as their YAML text (a list travels as "[64, 64]").
    values = [(a.split("=", 1)[0], yaml_value(a.split("=", 1)[1])) for a in spec["fixed"]]
    values += [(k, yaml_value(v) if isinstance(v, str) else v) for k, v in params.items()]
    for key, value in values:
        node = root
        *parents, leaf = key.split(".")
        for k in parents:
            if not isinstance(node.get(k), dict):
                node[k] = {}
            node = node[k]
        node[leaf] = value
    with open(path, "w") as f:
        f.write(f"# {spec['experiment']} with, for this trial: "
                + " ".join(f"{k}={v}" for k, v in params.items()) + "\n")
        yaml.safe_dump(root, f, sort_keys=False)


def train(spec, run_dir, seed, episodes, experiment, resume):
    # A resumed run continues with the config it started with (its config.yaml).
    cmd = [spec["valverl"], "train", experiment, "--seed", str(seed), "--episodes",
           str(episodes), "--out", run_dir, "--quiet"] + (["--resume"] if resume else [])
    with open(os.path.join(run_dir + ".log"), "a") as out:
        out.write("$ " + " ".join(cmd) + "\n")
        out.flush()
        rc = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT).returncode
    if rc != 0:
        with open(run_dir + ".log") as f:
            tail = "".join(f.readlines()[-5:])
        raise RuntimeError(f"valverl train exited {rc} for {run_dir}:\n{tail}")
    with open(run_dir + ".log") as f:
        guide = [l.split("guide mse")[1].split()[0] for l in f if "guide mse" in l]
    return float(guide[-1]) if guide else float("nan")


def objective(spec, trial):
    params = {p["key"]: suggest(trial, p) for p in spec["params"]}
    assignments = [f"{k}={v}" for k, v in params.items()]
    trial_dir = os.path.join(spec["out"], f"trial_{trial.number:04d}")
    os.makedirs(trial_dir, exist_ok=True)
    trial.set_user_attr("dir", trial_dir)
    trial.set_user_attr("set", assignments)
    metric, seeds = spec["objective"]["metric"], spec["seeds"]
    runs = {s: os.path.join(trial_dir, f"seed{s}") for s in seeds}
    experiment = os.path.join(trial_dir, "experiment.yaml")
    trial_experiment(spec, params, experiment)
    ends = list(range(spec["chunk"], spec["episodes"] + 1, spec["chunk"]))
    guide = float("nan")
    for i, end in enumerate(ends):
        values = []
        for s in seeds:
            guide = train(spec, runs[s], s, end, experiment, resume=i > 0)
            values.append(eval_table(runs[s], metric)[1][-1])
        value = sum(values) / len(values)
        trial.report(value, end)
        log(f"trial {trial.number}: episode {end}: {metric} {value:.6g}")
        if trial.should_prune():
            trial.set_user_attr("pruned_at", end)
            raise optuna.TrialPruned()
    k = spec["objective"]["last"]
    finals = [sum(eval_table(runs[s], metric)[1][-k:]) / k for s in seeds]
    trial.set_user_attr("per_seed", finals)
    trial.set_user_attr("guide_" + metric, guide)  # the guide's MSE on the same references
    return sum(finals) / len(finals)


def make_sampler(s):
    if s["type"] == "random":
        return optuna.samplers.RandomSampler(seed=s["seed"])
    return optuna.samplers.TPESampler(seed=s["seed"], n_startup_trials=s["n_startup_trials"],
                                      multivariate=s["multivariate"])


def make_pruner(p):
    if p["type"] == "none":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(n_startup_trials=p["n_startup_trials"],
                                       n_warmup_steps=p["n_warmup_steps"],
                                       interval_steps=p["interval_steps"])


def write_summary(spec, study):
    """trials.csv (one row per trial of the whole study, every worker's) and best.json."""
    keys = [p["key"] for p in spec["params"]]
    with open(os.path.join(spec["out"], "trials.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["number", "state", "value", "last_step"] + keys)
        for t in study.trials:
            last = max(t.intermediate_values) if t.intermediate_values else ""
            w.writerow([t.number, t.state.name, "" if t.value is None else t.value, last] +
                       [t.params.get(k, "") for k in keys])
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        return None
    b = study.best_trial
    best = {"study": study.study_name, "number": b.number, "value": b.value,
            "metric": spec["objective"]["metric"], "params": b.params,
            "set": b.user_attrs.get("set", []), "dir": b.user_attrs.get("dir", ""),
            "complete": len(done), "pruned": sum(t.state == optuna.trial.TrialState.PRUNED
                                                 for t in study.trials)}
    with open(os.path.join(spec["out"], "best.json"), "w") as f:
        json.dump(best, f, indent=2)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("resolved", help="the resolved search JSON written by `valverl tune-hp`")
    spec = json.load(open(ap.parse_args().resolved))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=spec["study_name"], storage=spec["storage"],
                                direction=spec["objective"]["direction"],
                                sampler=make_sampler(spec["sampler"]),
                                pruner=make_pruner(spec["pruner"]), load_if_exists=True)
    log(f"tune-hp: study {spec['study_name']} in {spec['storage']}: "
        f"{len(study.trials)} trials so far, adding {spec['trials']} ({spec['jobs']} at a time)")
    # A failing run fails its trial (state FAIL, its log's tail printed), not the study.
    study.optimize(lambda t: objective(spec, t), n_trials=spec["trials"], n_jobs=spec["jobs"],
                   catch=(RuntimeError,))
    best = write_summary(spec, study)
    states = {}
    for t in study.trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    log("tune-hp: trials " + ", ".join(f"{k.lower()} {v}" for k, v in sorted(states.items())))
    if best is None:
        log("tune-hp: no trial completed")
        return 1
    log(f"tune-hp: best trial {best['number']}: {best['metric']} {best['value']:.6g}")
    log(f"  valverl train {os.path.join(best['dir'], 'experiment.yaml')}   # the best trial's experiment")
    log(f"  (all trials: {os.path.join(spec['out'], 'trials.csv')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
