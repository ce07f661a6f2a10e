"""An independent reference for DSMPC on the paper's scenarios: the same
per-agent nonlinear program (docs/method.md#subproblem), written in CasADi and solved by
IPOPT, over the same synchronous closed loop (estimates, consensus input
tau, compatibility bound eta, DCLF bound beta), compared with a dsmpc run
of the same scenario.

    benches/ipopt-reference [SCENARIO] [-- dsmpc run options]

(the wrapper makes the virtual environment, builds dsmpc and runs both).
Directly: python benches/ipopt_reference.py SCENARIO DSMPC_OUT_DIR, where
DSMPC_OUT_DIR holds the metrics.json and trajectory.csv of a dsmpc run.

Covers scenarios of the paper's vehicle (docs/method.md#paper-vehicle) with circle obstacles,
constant leaders and no inter-agent avoidance: paper-3v and paper-3v-b.

The program of agent i at step t, as the runtime states it:
  min  sum_{k<Tp} ||u(k)||_R^2 + sum_{k=1..Tp} sum_e ||x(k) - x_e^a(k) - d_e||_Q^2 + rho^2
  s.t. x(k+1) = f(x(k), u(k)), x(0) = x_i(t), u(k) in U, x(k) in X (k >= 1),
       psi_m(x(k), u(k)) >= 0 for every obstacle, k = 0..Tp-1      (DHCBF)
       ||x(k) - x_i^a(k)||_Q <= eta, k = 1..Tp-1                    (compatibility)
       sum_e v(x(Tp) - x_e^a(Tp) - d_e) <= beta + rho, rho >= 0     (DCLF)
with v(y) = ||y||^2, beta = lambda v*(t-1) (lambda^Tp v at the initial
estimates at t = 0), eta = gamma sum_e ||x(0) - x_e^a(0) - d_e||_Q /
(delta (Tp - 1) sum_e max_{1<=k<Tp} ||x_i^a(k) - x_e^a(k) - d_e||_Q)
(no bound when the denominator vanishes). Estimates: x_i^a(.|t+1) is the
rollout from x_i(t+1) of u*(1..Tp-1|t) followed by tau_i = sat_U(-K sum_e
(x_i*(Tp|t) - x_e*(Tp|t) - d_e)).
"""

import csv
import json
import math
import sys
import time
import tomllib

import casadi as ca
import numpy as np


def load(path):
    """The scenario's agents, leaders, edges and obstacles, with defaults applied."""
    with open(path, "rb") as f:
        s = tomllib.load(f)
    defaults = s.get("defaults", {})
    agents = []
    for a in s["agents"]:
        merged = {**defaults, **a}
        if merged.get("model", "paper_vehicle") != "paper_vehicle":
            sys.exit(f"{path}: agent {a['name']}: only the paper's vehicle is covered here")
        phi = merged.get("phi", 0.5)
        agents.append({
            "name": str(a["name"]),
            "x0": np.array(merged["x0"], float),
            "a": merged["params"]["a"],
            "x_min": np.array(merged["state_min"], float),
            "x_max": np.array(merged["state_max"], float),
            "u_min": np.array(merged["input_min"], float),
            "u_max": np.array(merged["input_max"], float),
            "q": np.diag(merged["q"]),
            "r": np.diag(merged["r"]),
            "k": np.array(merged["k"], float),
            "phi": [phi, phi] if np.isscalar(phi) else list(phi),
        })
    if "avoidance" in s:
        sys.exit(f"{path}: inter-agent avoidance is not covered here")
    names = {a["name"]: i for i, a in enumerate(agents)}
    leaders = {str(l["name"]): np.array(l["state"], float) for l in s.get("leaders", [])}
    edges = []
    for e in s["edges"]:
        src = str(e["from"])
        edges.append({
            "from": ("agent", names[src]) if src in names else ("leader", src),
            "to": names[str(e["to"])],
            "offset": np.array(e["offset"], float),
        })
    obstacles = []
    for o in s.get("obstacles", []):
        if o["barrier"] != "circle":
            sys.exit(f"{path}: obstacle {o['name']}: only circles are covered here")
        obstacles.append((o["params"]["cx"], o["params"]["cy"], o["params"]["r"]))
    c = s["controller"]
    return {
        "name": s["name"], "delta": s["delta"], "steps": s["steps"],
        "tp": c["tp"], "gamma": c["gamma"], "lam": c["lambda"],
        "agents": agents, "leaders": leaders, "edges": edges, "obstacles": obstacles,
    }


def step(x, u, delta, a):
    """The paper's vehicle, docs/method.md#paper-vehicle (works on numbers and on CasADi symbols)."""
    return ca.vertcat(
        x[0] + delta * x[2],
        x[1] + delta * x[3],
        x[2] + delta * (a * x[2] ** 3 + u[0]),
        x[3] + delta * (a * x[3] ** 3 + u[1]),
    )


def psi_m(x, u, obstacle, phi, delta, a):
    """psi_2 of the circle barrier (relative degree 2): the DHCBF row."""
    cx, cy, r = obstacle
    h = lambda z: (z[0] - cx) ** 2 + (z[1] - cy) ** 2 - r * r
    free = lambda z: step(z, [0.0, 0.0], delta, a)
    psi1 = lambda z: h(free(z)) - (1 - phi[0]) * h(z)
    return psi1(step(x, u, delta, a)) - (1 - phi[1]) * psi1(x)


def edges_into(p, i):
    return [e for e in p["edges"] if e["to"] == i]


class AgentProgram:
    """Agent i's program, built once with its data as parameters."""

    def __init__(self, p, i):
        ag, tp, nx, nu = p["agents"][i], p["tp"], 4, 2
        self.i, self.tp, self.edges = i, tp, edges_into(p, i)
        ne = len(self.edges)
        u = ca.SX.sym("u", nu, tp)
        x = ca.SX.sym("x", nx, tp)  # x(1..Tp)
        rho = ca.SX.sym("rho")
        x0 = ca.SX.sym("x0", nx)
        targets = ca.SX.sym("targets", nx, (tp + 1) * ne)  # x_e^a(0..Tp) per edge
        own = ca.SX.sym("own", nx, tp + 1)  # x_i^a(0..Tp)
        beta = ca.SX.sym("beta")
        states = [x0] + [x[:, k] for k in range(tp)]
        target = lambda e, k: targets[:, e * (tp + 1) + k]
        q, r = ag["q"], ag["r"]
        cost = rho ** 2
        for k in range(tp):
            cost += ca.mtimes([u[:, k].T, r, u[:, k]])
        for k in range(1, tp + 1):
            for e, edge in enumerate(self.edges):
                y = states[k] - target(e, k) - edge["offset"]
                cost += ca.mtimes([y.T, q, y])
        g, self.lbg, self.ubg = [], [], []

        def row(expr, lo, hi):
            g.append(expr)
            self.lbg += [lo] * expr.shape[0]
            self.ubg += [hi] * expr.shape[0]

        for k in range(tp):
            row(states[k + 1] - step(states[k], u[:, k], p["delta"], ag["a"]), 0.0, 0.0)
        for k in range(tp):
            for o in p["obstacles"]:
                row(psi_m(states[k], u[:, k], o, ag["phi"], p["delta"], ag["a"]), 0.0, ca.inf)
        self.compat_rows = slice(len(self.lbg), len(self.lbg) + tp - 1)
        for k in range(1, tp):
            d = states[k] - own[:, k]
            row(ca.mtimes([d.T, q, d]), -ca.inf, ca.inf)  # <= eta^2, set per solve
        v = 0
        for e, edge in enumerate(self.edges):
            y = states[tp] - target(e, tp) - edge["offset"]
            v += ca.dot(y, y)
        row(v - beta - rho, -ca.inf, 0.0)
        self.terminal = ca.Function("terminal", [x, targets], [v])
        z = ca.veccat(u, x, rho)
        self.lbz = np.concatenate([np.tile(ag["u_min"], tp), np.tile(ag["x_min"], tp), [0.0]])
        self.ubz = np.concatenate([np.tile(ag["u_max"], tp), np.tile(ag["x_max"], tp), [np.inf]])
        params = ca.veccat(x0, targets, own, beta)
        nlp = {"x": z, "f": cost, "g": ca.vertcat(*g), "p": params}
        options = {
            "ipopt.print_level": 0, "print_time": False, "record_time": True, "ipopt.sb": "yes",
            "ipopt.tol": 1e-8, "ipopt.max_iter": 500,
        }
        self.solver = ca.nlpsol(f"agent{i}", "ipopt", nlp, options)
        self.nu, self.nx = nu, nx
        self.inside = []  # IPOPT's own wall time of each solve (CasADi's call excluded)
        self.iterations = []  # IPOPT's iterations of each solve

    def solve(self, x0, targets, own, own_inputs, eta, beta):
        tp = self.tp
        ubg = np.array(self.ubg, float)
        ubg[self.compat_rows] = eta ** 2 if math.isfinite(eta) else np.inf
        # Warm start: the estimate the agent shared (its shifted plan), as dsmpc does.
        z0 = np.concatenate([own_inputs, own[:, 1:].T.ravel(), [0.0]])
        params = np.concatenate([x0, np.hstack(targets).T.ravel(), own.T.ravel(), [beta]])
        start = time.perf_counter()
        out = self.solver(x0=z0, p=params, lbx=self.lbz, ubx=self.ubz, lbg=np.array(self.lbg), ubg=ubg)
        seconds = time.perf_counter() - start
        stats = self.solver.stats()
        status = stats["return_status"]
        self.inside.append(stats["t_wall_total"])
        self.iterations.append(stats["iter_count"])
        z = np.array(out["x"]).ravel()
        u = z[: self.nu * tp].reshape(tp, self.nu)
        x = np.vstack([x0, z[self.nu * tp: self.nu * tp + self.nx * tp].reshape(tp, self.nx)])
        return u, x, status, seconds


def rollout(x0, inputs, delta, a):
    xs = [np.array(x0, float)]
    for u in inputs:
        xs.append(np.array(step(xs[-1], u, delta, a)).ravel())
    return np.array(xs)


def q_norm(q, y):
    return math.sqrt(max(float(y @ q @ y), 0.0))


def closed_loop(p):
    """The synchronous DSMPC loop with IPOPT; returns states, inputs, times, stop."""
    tp, n = p["tp"], len(p["agents"])
    programs = [AgentProgram(p, i) for i in range(n)]
    delta = p["delta"]
    xs = [np.array(a["x0"]) for a in p["agents"]]
    est_u = [np.zeros((tp, 2)) for _ in range(n)]
    est_x = [rollout(a["x0"], est_u[i], delta, a["a"]) for i, a in enumerate(p["agents"])]
    v_prev = [None] * n
    states, inputs, times, stop = [list(xs)], [], [], None

    def estimate_of(source):
        kind, j = source
        return est_x[j] if kind == "agent" else np.tile(p["leaders"][j], (tp + 1, 1))

    for t in range(p["steps"]):
        plans = []
        for i, prog in enumerate(programs):
            ag = p["agents"][i]
            targets = [estimate_of(e["from"]).T for e in prog.edges]
            numerator = sum(q_norm(ag["q"], xs[i] - estimate_of(e["from"])[0] - e["offset"]) for e in prog.edges)
            zeta = sum(
                max(q_norm(ag["q"], est_x[i][k] - estimate_of(e["from"])[k] - e["offset"]) for k in range(1, tp))
                for e in prog.edges
            ) if tp >= 2 else 0.0
            eta = p["gamma"] * numerator / (delta * (tp - 1) * zeta) if zeta > 1e-12 else math.inf
            if v_prev[i] is None:
                v0 = float(prog.terminal(est_x[i][1:].T, np.hstack(targets)))
                beta = p["lam"] ** tp * v0
            else:
                beta = p["lam"] * v_prev[i]
            u, x, status, seconds = prog.solve(xs[i], targets, est_x[i].T, est_u[i].ravel(), eta, beta)
            times.append(seconds)
            if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
                stop = (t, ag["name"], status)
                break
            v_prev[i] = float(prog.terminal(x[1:].T, np.hstack(targets)))
            plans.append((u, x))
        if stop is not None:
            break
        terminal = lambda source: (
            plans[source[1]][1][tp] if source[0] == "agent" else p["leaders"][source[1]]
        )
        applied = []
        for i, (u, x) in enumerate(plans):
            ag = p["agents"][i]
            s = sum(x[tp] - terminal(e["from"]) - e["offset"] for e in programs[i].edges)
            tau = np.clip(-ag["k"] @ s, ag["u_min"], ag["u_max"])
            xs[i] = np.array(step(xs[i], u[0], delta, ag["a"])).ravel()
            est_u[i] = np.vstack([u[1:], tau])
            est_x[i] = rollout(xs[i], est_u[i], delta, ag["a"])
            applied.append(u[0])
        states.append(list(xs))
        inputs.append(applied)
    inside = [s for prog in programs for s in prog.inside]
    iterations = [s for prog in programs for s in prog.iterations]
    return states, inputs, times, stop, inside, iterations


def cost_of(p, states, inputs):
    """Table 1's cost on the states reached."""
    total = 0.0
    for t in range(len(inputs)):
        for e in p["edges"]:
            kind, j = e["from"]
            xj = states[t][j] if kind == "agent" else p["leaders"][j]
            total += float(np.sum((states[t][e["to"]] - xj - e["offset"]) ** 2 * np.diag(p["agents"][e["to"]]["q"])))
        for i, u in enumerate(inputs[t]):
            total += float(u @ p["agents"][i]["r"] @ u)
    return total


def read_dsmpc(p, out):
    """States and inputs of a dsmpc run's trajectory.csv, and its metrics."""
    with open(f"{out}/metrics.json") as f:
        metrics = json.load(f)
    names = [a["name"] for a in p["agents"]]
    rows = {}
    with open(f"{out}/trajectory.csv") as f:
        for r in csv.DictReader(f):
            rows[(int(r["step"]), r["agent"])] = r
    steps = metrics["steps"]
    states = [[np.array([float(rows[(t, a)][k]) for k in ("px", "py", "vx", "vy")]) for a in names] for t in range(steps + 1)]
    inputs = [[np.array([float(rows[(t, a)][k]) for k in ("ux", "uy")]) for a in names] for t in range(steps)]
    return states, inputs, metrics


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: ipopt_reference.py SCENARIO DSMPC_OUT_DIR")
    p = load(sys.argv[1])
    ours, our_inputs, metrics = read_dsmpc(p, sys.argv[2])
    # The dsmpc run's Tp and gamma, so that its command line's overrides hold here too.
    p["tp"], p["gamma"] = metrics["tp"], metrics["gamma"]
    wall = time.perf_counter()
    states, inputs, times, stop, inside, iterations = closed_loop(p)
    wall = time.perf_counter() - wall
    print(f"scenario {p['name']}: Tp {p['tp']}, gamma {p['gamma']}, {p['steps']} steps")
    status = "solved" if stop is None else f"infeasible at step {stop[0]} (agent {stop[1]}: {stop[2]})"
    print(f"IPOPT:  {status}, cost {cost_of(p, states, inputs):.4f}")
    print(f"dsmpc:  {metrics['status']}, cost {cost_of(p, ours, our_inputs):.4f} (metrics.json {metrics['cost']:.4f})")
    common = min(len(states), len(ours))
    gap = max(np.linalg.norm(states[t][i] - ours[t][i]) for t in range(common) for i in range(len(p["agents"])))
    print(f"largest state difference over {common - 1} common steps: {gap:.3e}")
    times = np.array(times)
    ref_mean = float(times.mean())
    act = metrics["act_mean_s"]
    print(
        f"agent step: IPOPT mean {ref_mean * 1e3:.3f} ms (median {np.median(times) * 1e3:.3f}, "
        f"p99 {np.percentile(times, 99) * 1e3:.3f}; {len(times)} solves, loop {wall:.1f} s); "
        f"dsmpc act {act * 1e3:.3f} ms"
    )
    print(
        f"inside IPOPT (its t_wall_total, CasADi's call excluded): mean {np.mean(inside) * 1e3:.3f} ms; "
        f"IPOPT iterations per solve: mean {np.mean(iterations):.1f}"
    )
    print(f"ratio (IPOPT / dsmpc, mean agent step): {ref_mean / act:.1f}x; inside IPOPT only: {np.mean(inside) / act:.1f}x")


if __name__ == "__main__":
    main()
