"""The paper's three workbooks (algorithm steps 3.B.f-h, 3.C-D and 4), written with openpyxl in write-only mode.

Sheet naming (Excel allows 31 characters, no ``[]:*?/\\``): runs are labelled ``r1``, ``r2``, ... in start-time order
and every workbook's first sheet ``runs`` maps a label to its run id, algorithm and seed; a phase is ``learn`` or
``exec``; a leg ``R`` or ``L``.

1. ``intermediate_results.xlsx``: a sheet per run of a session and phase, ``r1 s25 learn``: one row per tick (current
   state, action selected, following state, simulated time, immediate reward, random value, Q).
2. ``final_results.xlsx``: ``totals`` (one row per episode: total reward, mean random value, total time, iterations,
   and the episode's sheet name), ``r1 s25 rewards`` (per session, with line charts), then a sheet per episode,
   ``r1 s25 learn 3 R knee``: the final Q matrix (states by actions) with the optimal strategy (greedy action per
   state) and the episode's totals. By default a Q row that is zero for every action (a state never updated) is
   left out and the sheet says how many were; ``full_q=True`` writes every state.
3. ``iterations_durations.xlsx``: ``episodes`` (one row per episode: iterations to reach the target, reached,
   wall and simulated duration) and ``r1 s25`` per session (episode by joint and phase, with line charts).

Every table sheet has a frozen header row and number formats. A table longer than Excel's 1,048,576 rows continues
on ``<name> (2)``, ``<name> (3)``, ... each with the header again.
"""

from __future__ import annotations

import pathlib

import numpy as np

EXCEL_MAX_ROWS = 1_048_576
MAX_NAME = 31
_BAD = set('[]:*?/\\')
PHASE_WORD = {"learn": "learn", "execute": "exec"}
FMT = {"int": "0", "float": "0.0000", "ms": "0.000", "text": None, "bool": None}


def sheet_name(*parts, used: set | None = None) -> str:
    """A valid, unique sheet name from parts joined by spaces (cut to 31 characters, made unique with ~k)."""
    name = "".join(ch for ch in " ".join(str(p) for p in parts if p != "") if ch not in _BAD)[:MAX_NAME]
    if used is not None:
        base, k = name, 2
        while name in used:
            suffix = f"~{k}"
            name = base[:MAX_NAME - len(suffix)] + suffix
            k += 1
        used.add(name)
    return name


class _Writer:
    """A write-only workbook with named styles per number format and the row-limit split."""

    def __init__(self, max_rows: int = EXCEL_MAX_ROWS):
        from openpyxl import Workbook
        from openpyxl.cell import WriteOnlyCell
        from openpyxl.styles import Font

        self.wb = Workbook(write_only=True)
        self.max_rows = max_rows
        self.used: set[str] = set()
        self._cell = WriteOnlyCell
        self.sheets: list[str] = []
        from openpyxl.worksheet._write_only import WriteOnlyWorksheet

        self._ws_class = WriteOnlyWorksheet
        # Styled template cells per (format, column), shared by every sheet: a cell's style lives in the
        # workbook and a write-only row is serialised on append, so one template per column carries each value
        # in turn (building a styled cell per value cost more than writing it).
        self._fmt: dict = {}
        self._font = Font(bold=True)

    def _template(self, ws, kind, col):
        key = (kind, col)
        if key not in self._fmt:
            c = self._cell(ws)
            if kind == "header":
                c.font = self._font
            else:
                c.number_format = FMT[kind]
            self._fmt[key] = c
        return self._fmt[key]

    def _sheet(self, name: str):
        # Names are already unique (self.used); skip openpyxl's O(sheets) duplicate check per new sheet, which
        # made a workbook of 3,000 episode sheets quadratic.
        sheets, self.wb._sheets = self.wb._sheets, []
        try:
            ws = self._ws_class(parent=self.wb, title=name)
        finally:
            self.wb._sheets = sheets
        sheets.append(ws)
        ws.freeze_panes = "A2"
        self.sheets.append(name)
        return ws

    def _templates(self, ws, kinds):
        return [None if FMT[kind] is None else self._template(ws, kind, i) for i, kind in enumerate(kinds)]

    def _header(self, ws, header):
        row = []
        for i, h in enumerate(header):
            c = self._template(ws, "header", i)
            c.value = h
            row.append(c)
        ws.append(row)

    def table(self, base: str, header, kinds, rows, widths=None) -> list:
        """Write rows (iterable of sequences) under a frozen header, splitting at the row limit; returns sheets."""
        made = []
        ws = None
        n = self.max_rows
        for values in rows:
            if n >= self.max_rows:
                name = base if not made else sheet_name(base[:MAX_NAME - 5], f"({len(made) + 1})", used=self.used)
                if not made:
                    self.used.add(base)
                ws = self._sheet(name)
                if widths:
                    for letter, w in widths.items():
                        ws.column_dimensions[letter].width = w
                self._header(ws, header)
                tmpl = self._templates(ws, kinds)
                made.append(ws)
                n = 1
            out = []
            for t, v in zip(tmpl, values):
                if t is None or v is None:
                    out.append(v)
                else:
                    t.value = v
                    out.append(t)
            ws.append(out)
            n += 1
        if not made:
            self.used.add(base)
            ws = self._sheet(base)
            self._header(ws, header)
            made.append(ws)
        return made

    def line_chart(self, ws, title, y_title, first_row, last_row, cols, anchor, x_title="episode"):
        """Add a native line chart of columns cols (1-based, header in row 1) over rows first..last to ws."""
        from openpyxl.chart import LineChart, Reference

        ch = LineChart()
        ch.title = title
        ch.y_axis.title = y_title
        ch.x_axis.title = x_title
        ch.height, ch.width = 7.5, 16
        for col in cols:
            ch.add_data(Reference(ws, min_col=col, min_row=first_row - 1, max_row=last_row), titles_from_data=True)
        ch.set_categories(Reference(ws, min_col=1, min_row=first_row, max_row=last_row))
        ws.add_chart(ch, anchor)

    def save(self, path: pathlib.Path) -> None:
        """Save the workbook."""
        self.wb.save(path)


def _runs_sheet(w: _Writer, runs) -> None:
    rows = ([r.label, r.run_id, r.algorithm, int(r.seed), r.status, r.group] for r in runs.itertuples())
    w.table("runs", ["label", "run_id", "algorithm", "seed", "status", "group"],
            ["text", "text", "text", "int", "text", "text"], rows, widths={"B": 30})


def _py(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return None if np.isnan(v) else float(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def write_intermediate(con, runs, path: pathlib.Path, max_rows: int = EXCEL_MAX_ROWS) -> list[str]:
    """Workbook 1: a sheet per run of a session and phase, one row per tick; returns the sheet names."""
    from biplab.analysis.queries import steps_query

    w = _Writer(max_rows)
    _runs_sheet(w, runs)
    label = dict(zip(runs["run_id"], runs["label"]))
    cols = con.execute(steps_query(runs)).fetchnumpy()
    header = ["stride", "leg", "joint", "iteration", "tick", "current state", "action selected", "following state",
              "total time (s, simulated)", "immediate reward", "random value", "explored", "Q(s,a) after update"]
    kinds = ["int", "text", "text", "int", "int", "int", "int", "int", "float", "float", "float", "bool", "float"]
    names = ["stride", "leg", "joint", "iteration", "step", "state", "action", "next_state", "sim_time_s", "reward",
             "random_value", "explored", "q_value"]
    n = len(cols["run_id"])
    key = list(zip(cols["run_id"], cols["n_strides"], cols["phase"])) if n else []
    lists = {c: [_py(v) for v in cols[c]] if c in ("random_value",) else cols[c].tolist() for c in names}
    if "random_value" in cols and hasattr(cols["random_value"], "mask"):
        mask = np.ma.getmaskarray(cols["random_value"])
        lists["random_value"] = [None if m else float(v) for v, m in zip(cols["random_value"].data, mask)]
    start = 0
    for i in range(1, n + 1):
        if i == n or key[i] != key[start]:
            run_id, n_strides, phase = key[start]
            rows = (tuple(lists[c][j] for c in names) for j in range(start, i))
            w.table(sheet_name(label[run_id], f"s{int(n_strides)}", PHASE_WORD[phase]), header, kinds, rows)
            start = i
    w.save(path)
    return w.sheets


def _episode_sheet_name(label, e) -> str:
    return sheet_name(label, f"s{int(e.n_strides)}", PHASE_WORD[e.phase], int(e.stride), e.leg[0].upper(), e.joint)


def write_final(con, runs, path: pathlib.Path, full_q: bool = False, max_rows: int = EXCEL_MAX_ROWS) -> list[str]:
    """Workbook 2: per-episode totals, per-session reward charts, and a sheet per episode with its final Q matrix
    and optimal strategy; returns the sheet names."""
    from biplab.analysis.queries import episodes_frame, q_values_arrays

    w = _Writer(max_rows)
    _runs_sheet(w, runs)
    label = dict(zip(runs["run_id"], runs["label"]))
    eps = episodes_frame(con, runs)
    eps["sheet"] = [_episode_sheet_name(label[e.run_id], e) for e in eps.itertuples()]
    reserved = set(eps["sheet"])
    w.used |= {"totals"}
    tot_rows = ([label[e.run_id], int(e.n_strides), e.phase, int(e.episode), int(e.stride), e.leg, e.joint,
                 float(e.total_reward), _py(e.mean_random), float(e.duration_s), int(e.iterations), e.sheet]
                for e in eps.itertuples())
    w.used.discard("totals")
    w.table("totals", ["run", "strides", "phase", "episode", "stride", "leg", "joint", "total reward",
                       "mean random value", "total time (s, wall)", "iterations", "sheet"],
            ["text", "int", "text", "int", "int", "text", "text", "float", "float", "float", "int", "text"], tot_rows)
    # per session: episode x (joint, phase) of total reward and mean random value, with charts
    for (run_id, n_strides), part in eps.groupby(["run_id", "n_strides"], sort=False):
        wide_r = part.pivot_table(index="episode", columns=["joint", "phase"], values="total_reward")
        wide_m = part[part["phase"] == "learn"].pivot_table(index="episode", columns="joint", values="mean_random")
        cols_r = [(j, p) for p in ("learn", "execute") for j in ("hip", "knee", "ankle") if (j, p) in wide_r]
        cols_m = [j for j in ("hip", "knee", "ankle") if j in wide_m]
        header = (["episode"] + [f"reward {j} {PHASE_WORD[p]}" for j, p in cols_r]
                  + [f"mean random {j} learn" for j in cols_m])
        idx = wide_r.index
        rows = ([int(k)] + [_py(wide_r.at[k, c]) for c in cols_r]
                + [_py(wide_m.at[k, c]) if k in wide_m.index else None for c in cols_m] for k in idx)
        name = sheet_name(label[run_id], f"s{int(n_strides)}", "rewards", used=w.used | reserved)
        (ws, *_) = w.table(name, header, ["int"] + ["float"] * (len(header) - 1), rows)
        last = len(idx) + 1
        if last > 1:
            col = len(header) + 2
            w.line_chart(ws, f"Total reward per episode, {n_strides} strides", "total reward", 2, last,
                         range(2, 2 + len(cols_r)), f"{_letter(col)}2")
            if cols_m:
                w.line_chart(ws, f"Mean random value per episode (learning), {n_strides} strides",
                             "mean random value", 2, last, range(2 + len(cols_r), 2 + len(cols_r) + len(cols_m)),
                             f"{_letter(col)}18")
    # a sheet per episode: the final Q matrix
    q = q_values_arrays(con, runs)
    n = len(q["run_id"])
    keys = list(zip(q["run_id"], q["phase"], q["n_strides"], q["stride"], q["leg"], q["joint"])) if n else []
    bounds = {}
    start = 0
    for i in range(1, n + 1):
        if i == n or keys[i] != keys[start]:
            bounds[keys[start]] = (start, i)
            start = i
    states, actions, qv = q["state"], q["action"], q["q"]
    for e in eps.itertuples():
        k = (e.run_id, e.phase, e.n_strides, e.stride, e.leg, e.joint)
        a, b = bounds.get(k, (0, 0))
        n_act = int(actions[a:b].max()) + 1 if b > a else 0
        s_ids = np.unique(states[a:b])
        mat = np.zeros((len(s_ids), n_act))
        mat[np.searchsorted(s_ids, states[a:b]), actions[a:b]] = qv[a:b]
        keep = np.ones(len(s_ids), bool) if full_q else np.any(mat != 0.0, axis=1)
        best = mat.argmax(axis=1) if n_act else np.zeros(len(s_ids), int)
        facts = [("total reward", float(e.total_reward)), ("mean random value", _py(e.mean_random)),
                 ("total time (s, wall)", float(e.duration_s)), ("iterations", int(e.iterations)),
                 ("reached goal", bool(e.reached_goal)), ("states in Q matrix", int(len(s_ids))),
                 ("zero rows left out", int((~keep).sum()))]
        header = ["state"] + [f"Q a{j}" for j in range(n_act)] + ["optimal action", "", "episode", ""]
        kinds = ["int"] + ["float"] * n_act + ["int", "text", "text", "float"]
        kept = np.flatnonzero(keep)
        rows = []
        for r, i in enumerate(kept):
            rows.append([int(s_ids[i])] + mat[i].tolist() + [int(best[i]), None]
                        + (list(facts[r]) if r < len(facts) else [None, None]))
        for r in range(len(kept), len(facts)):
            rows.append([None] * (n_act + 3) + list(facts[r]))
        w.table(e.sheet, header, kinds, rows)
    w.save(path)
    return w.sheets


def _letter(col: int) -> str:
    from openpyxl.utils import get_column_letter

    return get_column_letter(col)


def write_iterations(con, runs, path: pathlib.Path, max_rows: int = EXCEL_MAX_ROWS) -> list[str]:
    """Workbook 3: iterations to reach the target and durations per episode, with per-session charts."""
    from biplab.analysis.queries import episodes_frame

    w = _Writer(max_rows)
    _runs_sheet(w, runs)
    label = dict(zip(runs["run_id"], runs["label"]))
    eps = episodes_frame(con, runs)
    rows = ([label[e.run_id], int(e.n_strides), e.phase, int(e.episode), int(e.stride), e.leg, e.joint,
             int(e.iterations), bool(e.reached_goal), float(e.duration_s), float(e.iterations) * 0.01,
             int(e.lookup_misses), bool(e.fell)] for e in eps.itertuples())
    w.table("episodes", ["run", "strides", "phase", "episode", "stride", "leg", "joint", "iterations to target",
                         "reached target", "duration (s, wall)", "duration (s, simulated ticks)", "lookup misses",
                         "fell"],
            ["text", "int", "text", "int", "int", "text", "text", "int", "bool", "float", "float", "int", "bool"],
            rows)
    for (run_id, n_strides), part in eps.groupby(["run_id", "n_strides"], sort=False):
        it = part.pivot_table(index="episode", columns=["joint", "phase"], values="iterations")
        du = part.pivot_table(index="episode", columns=["joint", "phase"], values="duration_s")
        cols = [(j, p) for j in ("ankle", "knee", "hip") for p in ("learn", "execute") if (j, p) in it]
        header = (["episode"] + [f"iterations {j} {PHASE_WORD[p]}" for j, p in cols]
                  + [f"duration s {j} {PHASE_WORD[p]}" for j, p in cols])
        rows = ([int(k)] + [_py(it.at[k, c]) for c in cols] + [_py(du.at[k, c]) for c in cols] for k in it.index)
        (ws, *_) = w.table(sheet_name(label[run_id], f"s{int(n_strides)}", used=w.used), header,
                           ["int"] * (1 + len(cols)) + ["float"] * len(cols), rows)
        last = len(it.index) + 1
        if last > 1:
            anchor_col = _letter(len(header) + 2)
            for i, joint in enumerate(("ankle", "knee", "hip")):
                jc = [2 + k for k, c in enumerate(cols) if c[0] == joint]
                if jc:
                    w.line_chart(ws, f"{joint}: iterations, learning vs execution, {n_strides} strides",
                                 "iterations (ticks)", 2, last, jc, f"{anchor_col}{2 + 16 * i}")
            w.line_chart(ws, f"Total time per episode, {n_strides} strides", "duration (s, wall)", 2, last,
                         range(2 + len(cols), 2 + 2 * len(cols)), f"{anchor_col}{2 + 16 * 3}")
    w.save(path)
    return w.sheets


WORKBOOKS = {"intermediate_results.xlsx": write_intermediate, "final_results.xlsx": write_final,
             "iterations_durations.xlsx": write_iterations}


def write_workbooks(con, runs, out: pathlib.Path, full_q: bool = False) -> list[pathlib.Path]:
    """Write the three workbooks into out; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in WORKBOOKS.items():
        p = out / name
        if fn is write_final:
            fn(con, runs, p, full_q=full_q)
        else:
            fn(con, runs, p)
        paths.append(p)
    return paths
