"""The paper's three workbooks (algorithm steps 3.B.f-h, 3.C-D and 4), written in write-only (streaming) mode.

Rows stream into each sheet's archive member as they are produced, as openpyxl's write-only mode does, but by
``_Writer`` here: the same package openpyxl write-only writes (inline strings, a cell style per number format,
frozen header), without openpyxl's per-cell objects and per-sheet temporary files, which made the ~3,000 episode
sheets of the default experiment take ~16 s. The native line charts and their drawings are openpyxl's chart classes
serialised into the package; every workbook reads back with openpyxl. Empty, NaN and infinite values leave the cell
empty (Excel has no such numbers).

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


_NS_MAIN = "http://schemas.openxmlformats.org/spreadsheetml/2006/main"
_NS_REL = "http://schemas.openxmlformats.org/officeDocument/2006/relationships"
_NS_PKG = "http://schemas.openxmlformats.org/package/2006/relationships"
_CT = "application/vnd.openxmlformats-officedocument."
# cellXfs, in this order: 0 default, 1 bold header, then one per number format of FMT
_STYLE = {"header": ' s="1"', "int": ' s="2"', "float": ' s="3"', "ms": ' s="4"', "text": "", "bool": ""}
_STYLES_XML = (
    f'<styleSheet xmlns="{_NS_MAIN}"><numFmts count="2"><numFmt numFmtId="164" formatCode="0.0000"/>'
    '<numFmt numFmtId="165" formatCode="0.000"/></numFmts><fonts count="2"><font><name val="Calibri"/>'
    '<family val="2"/><color theme="1"/><sz val="11"/><scheme val="minor"/></font><font><b val="1"/></font>'
    '</fonts><fills count="2"><fill><patternFill/></fill><fill><patternFill patternType="gray125"/></fill></fills>'
    '<borders count="1"><border><left/><right/><top/><bottom/><diagonal/></border></borders>'
    '<cellStyleXfs count="1"><xf numFmtId="0" fontId="0" fillId="0" borderId="0"/></cellStyleXfs>'
    '<cellXfs count="5"><xf numFmtId="0" fontId="0" fillId="0" borderId="0" xfId="0"/>'
    '<xf numFmtId="0" fontId="1" fillId="0" borderId="0" xfId="0" applyFont="1"/>'
    '<xf numFmtId="1" fontId="0" fillId="0" borderId="0" xfId="0" applyNumberFormat="1"/>'
    '<xf numFmtId="164" fontId="0" fillId="0" borderId="0" xfId="0" applyNumberFormat="1"/>'
    '<xf numFmtId="165" fontId="0" fillId="0" borderId="0" xfId="0" applyNumberFormat="1"/></cellXfs>'
    '<cellStyles count="1"><cellStyle name="Normal" xfId="0" builtinId="0"/></cellStyles></styleSheet>')
_SHEET_HEAD = (f'<worksheet xmlns="{_NS_MAIN}" xmlns:r="{_NS_REL}"><sheetPr><outlinePr summaryBelow="1" '
               'summaryRight="1"/><pageSetUpPr/></sheetPr><sheetViews><sheetView workbookViewId="0">'
               '<pane ySplit="1" topLeftCell="A2" activePane="bottomLeft" state="frozen"/>'
               '<selection pane="bottomLeft" activeCell="A2" sqref="A2"/></sheetView></sheetViews>'
               '<sheetFormatPr baseColWidth="8" defaultRowHeight="15"/>')
_SHEET_TAIL = '<pageMargins left="0.75" right="0.75" top="1" bottom="1" header="0.5" footer="0.5"/>'
_ILLEGAL = __import__("re").compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")


def _col_letter(i: int) -> str:
    """1 -> A, 27 -> AA."""
    s = ""
    while i:
        i, r = divmod(i - 1, 26)
        s = chr(65 + r) + s
    return s


class _Sheet:
    """One worksheet being streamed into the archive (title is what chart references quote)."""

    def __init__(self, title: str, index: int):
        self.title = title
        self.index = index
        self.charts: list = []
        self.closed = False


class _Writer:
    """A streaming (write-only) XLSX writer with the row-limit split.

    Each sheet's XML goes straight into its compressed archive member while rows arrive, one row at a time, as
    openpyxl's write-only mode does, without openpyxl's per-cell objects and per-sheet temporary files (which
    cost ~15 s for the ~3,000 episode sheets of the default experiment). The package matches what openpyxl
    write-only writes (inline strings, one cell style per number format, frozen header row); native line charts
    and their drawings are serialised by openpyxl's chart classes. A sheet stays open for charts until the next
    sheet starts; the file appears at ``path`` on save.
    """

    def __init__(self, path: pathlib.Path, max_rows: int = EXCEL_MAX_ROWS):
        import zipfile

        self.path = pathlib.Path(path)
        self._part = self.path.with_name(self.path.name + ".part")
        self.zf = zipfile.ZipFile(self._part, "w", zipfile.ZIP_DEFLATED)
        self.max_rows = max_rows
        self.used: set[str] = set()
        self.sheets: list[str] = []
        self._all: list[_Sheet] = []
        self._open = None  # (sheet, stream, pending text chunks)
        self._n_drawings = 0
        self._n_charts = 0
        self._esc: dict[str, str] = {}
        self._letters = [_col_letter(i) for i in range(1, 257)]

    # -- cells -------------------------------------------------------------------------------------------------
    def _text(self, v: str) -> str:
        e = self._esc.get(v)
        if e is None:
            t = _ILLEGAL.sub("", v).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            space = ' xml:space="preserve"' if t != t.strip() else ""
            e = f'<is><t{space}>{t}</t></is>'
            if len(self._esc) < 100_000:
                self._esc[v] = e
        return e

    def _row(self, r: int, styles, values) -> str:
        out = [f'<row r="{r}">']
        add = out.append
        letters = self._letters
        for i, (s, v) in enumerate(zip(styles, values)):
            if v is None:
                continue
            t = type(v)
            if t is not float and t is not int and t is not str and t is not bool:
                v = v.item() if hasattr(v, "item") else str(v)  # numpy scalars
                t = type(v)
            ref = letters[i] if i < len(letters) else _col_letter(i + 1)
            if t is float:
                if v - v != 0.0:  # NaN or infinity: Excel has no such number, leave the cell empty
                    continue
                add(f'<c r="{ref}{r}"{s} t="n"><v>{v!r}</v></c>')
            elif t is bool:
                add(f'<c r="{ref}{r}" t="b"><v>{int(v)}</v></c>')
            elif t is int:
                add(f'<c r="{ref}{r}"{s} t="n"><v>{v}</v></c>')
            else:
                add(f'<c r="{ref}{r}"{s} t="inlineStr">{self._text(v)}</c>')
        add("</row>")
        return "".join(out)

    # -- sheets ------------------------------------------------------------------------------------------------
    def _close_open(self) -> None:
        if self._open is None:
            return
        ws, stream, chunks = self._open
        self._open = None
        tail = "</sheetData>" + _SHEET_TAIL + ('<drawing r:id="rId1"/>' if ws.charts else "") + "</worksheet>"
        chunks.append(tail)
        stream.write("".join(chunks).encode("utf-8"))
        stream.close()
        ws.closed = True
        if ws.charts:
            self._write_drawing(ws)

    def _write_drawing(self, ws: _Sheet) -> None:
        from openpyxl.drawing.spreadsheet_drawing import SpreadsheetDrawing
        from openpyxl.xml.functions import tostring

        self._n_drawings += 1
        drawing = SpreadsheetDrawing()
        drawing._id = self._n_drawings
        drawing.charts = list(ws.charts)
        for chart in drawing.charts:
            self._n_charts += 1
            chart._id = self._n_charts
        self.zf.writestr(f"xl/worksheets/_rels/sheet{ws.index}.xml.rels",
                         f'<Relationships xmlns="{_NS_PKG}"><Relationship Type="{_NS_REL}/drawing" '
                         f'Target="{drawing.path}" Id="rId1"/></Relationships>')
        self.zf.writestr(drawing.path[1:], tostring(drawing._write()))
        self.zf.writestr(f"xl/drawings/_rels/drawing{drawing._id}.xml.rels", tostring(drawing._write_rels()))
        for chart in drawing.charts:
            self.zf.writestr(chart.path[1:], tostring(chart._write()))
        ws.drawing = drawing

    def _sheet(self, name: str, widths=None) -> _Sheet:
        self._close_open()
        ws = _Sheet(name, len(self._all) + 1)
        self._all.append(ws)
        self.sheets.append(name)
        stream = self.zf.open(f"xl/worksheets/sheet{ws.index}.xml", "w", force_zip64=True)
        head = [_SHEET_HEAD]
        if widths:
            from openpyxl.utils import column_index_from_string

            cols = sorted((column_index_from_string(k), w) for k, w in widths.items())
            head.append("<cols>" + "".join(f'<col min="{i}" max="{i}" width="{w}" customWidth="1"/>'
                                           for i, w in cols) + "</cols>")
        head.append("<sheetData>")
        self._open = (ws, stream, head)
        return ws

    def _emit(self, text: str) -> None:
        chunks = self._open[2]
        chunks.append(text)
        if len(chunks) >= 2048:
            self._open[1].write("".join(chunks).encode("utf-8"))
            chunks.clear()

    def table(self, base: str, header, kinds, rows, widths=None) -> list:
        """Write rows (iterable of sequences) under a frozen header, splitting at the row limit; returns sheets."""
        made = []
        n = self.max_rows
        styles = [_STYLE[k] for k in kinds]
        head_styles = [_STYLE["header"]] * len(header)
        for values in rows:
            if n >= self.max_rows:
                name = base if not made else sheet_name(base[:MAX_NAME - 5], f"({len(made) + 1})", used=self.used)
                if not made:
                    self.used.add(base)
                made.append(self._sheet(name, widths))
                self._emit(self._row(1, head_styles, header))
                n = 1
            n += 1
            self._emit(self._row(n, styles, values))
        if not made:
            self.used.add(base)
            made.append(self._sheet(base, widths))
            self._emit(self._row(1, head_styles, header))
        return made

    def line_chart(self, ws, title, y_title, first_row, last_row, cols, anchor, x_title="episode"):
        """Add a native line chart of columns cols (1-based, header in row 1) over rows first..last to ws."""
        from openpyxl.chart import LineChart, Reference

        if ws.closed:
            raise ValueError(f"sheet {ws.title!r} is already written; add its charts before the next sheet")
        ch = LineChart()
        ch.title = title
        ch.y_axis.title = y_title
        ch.x_axis.title = x_title
        ch.height, ch.width = 7.5, 16
        for col in cols:
            ch.add_data(Reference(ws, min_col=col, min_row=first_row - 1, max_row=last_row), titles_from_data=True)
        ch.set_categories(Reference(ws, min_col=1, min_row=first_row, max_row=last_row))
        ch.anchor = anchor
        ws.charts.append(ch)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()
        return False

    def abort(self) -> None:
        """Drop the unfinished file (a failed write leaves nothing behind)."""
        import contextlib

        self._open = None
        with contextlib.suppress(Exception):
            self.zf.close()
        self._part.unlink(missing_ok=True)

    def save(self, path: pathlib.Path | None = None) -> None:
        """Finish the package (workbook, styles, content types) and move it to its path."""
        import os

        from openpyxl.writer.theme import theme_xml

        self._close_open()
        zf = self.zf
        esc = {ord("&"): "&amp;", ord("<"): "&lt;", ord(">"): "&gt;", ord('"'): "&quot;"}
        sheets = "".join(f'<sheet name="{ws.title.translate(esc)}" sheetId="{ws.index}" state="visible" '
                         f'r:id="rId{ws.index}"/>' for ws in self._all)
        zf.writestr("xl/workbook.xml",
                    f'<workbook xmlns="{_NS_MAIN}" xmlns:r="{_NS_REL}"><workbookPr/><bookViews><workbookView '
                    'activeTab="0"/></bookViews>' f"<sheets>{sheets}</sheets>"
                    '<calcPr calcId="124519" fullCalcOnLoad="1"/></workbook>')
        n = len(self._all)
        rels = "".join(f'<Relationship Type="{_NS_REL}/worksheet" Target="/xl/worksheets/sheet{ws.index}.xml" '
                       f'Id="rId{ws.index}"/>' for ws in self._all)
        zf.writestr("xl/_rels/workbook.xml.rels",
                    f'<Relationships xmlns="{_NS_PKG}">{rels}<Relationship Type="{_NS_REL}/styles" '
                    f'Target="styles.xml" Id="rId{n + 1}"/><Relationship Type="{_NS_REL}/theme" '
                    f'Target="theme/theme1.xml" Id="rId{n + 2}"/></Relationships>')
        zf.writestr("xl/styles.xml", _STYLES_XML)
        zf.writestr("xl/theme/theme1.xml", theme_xml)
        zf.writestr("docProps/app.xml", '<Properties xmlns="http://schemas.openxmlformats.org/officeDocument/2006/'
                    'extended-properties"><Application>biplab</Application></Properties>')
        zf.writestr("_rels/.rels",
                    f'<Relationships xmlns="{_NS_PKG}"><Relationship Type="{_NS_REL}/officeDocument" '
                    'Target="xl/workbook.xml" Id="rId1"/><Relationship Type="http://schemas.openxmlformats.org/'
                    'officeDocument/2006/relationships/extended-properties" Target="docProps/app.xml" Id="rId2"/>'
                    '</Relationships>')
        over = [("/xl/workbook.xml", "spreadsheetml.sheet.main+xml"), ("/xl/styles.xml", "spreadsheetml.styles+xml"),
                ("/xl/theme/theme1.xml", "theme+xml"), ("/docProps/app.xml", "extended-properties+xml")]
        over += [(f"/xl/worksheets/sheet{ws.index}.xml", "spreadsheetml.worksheet+xml") for ws in self._all]
        over += [(f"/xl/drawings/drawing{k}.xml", "drawing+xml") for k in range(1, self._n_drawings + 1)]
        over += [(f"/xl/charts/chart{k}.xml", "drawingml.chart+xml") for k in range(1, self._n_charts + 1)]
        zf.writestr("[Content_Types].xml",
                    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
                    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
                    '<Default Extension="xml" ContentType="application/xml"/>'
                    + "".join(f'<Override PartName="{p}" ContentType="{_CT}{t}"/>' for p, t in over) + "</Types>")
        zf.close()
        os.replace(self._part, path or self.path)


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

    with _Writer(path, max_rows) as w:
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
        w.save()
    return w.sheets


def _episode_sheet_name(label, e) -> str:
    return sheet_name(label, f"s{int(e.n_strides)}", PHASE_WORD[e.phase], int(e.stride), e.leg[0].upper(), e.joint)


def write_final(con, runs, path: pathlib.Path, full_q: bool = False, max_rows: int = EXCEL_MAX_ROWS) -> list[str]:
    """Workbook 2: per-episode totals, per-session reward charts, and a sheet per episode with its final Q matrix
    and optimal strategy; returns the sheet names."""
    from biplab.analysis.queries import episodes_frame, q_values_arrays

    with _Writer(path, max_rows) as w:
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
                ["text", "int", "text", "int", "int", "text", "text", "float", "float", "float", "int", "text"],
                tot_rows)
        # per session: episode x (joint, phase) of total reward and mean random value, with charts
        for (run_id, n_strides), part in eps.groupby(["run_id", "n_strides"], sort=False):
            wide_r = part.pivot_table(index="episode", columns=["joint", "phase"], values="total_reward")
            wide_m = part[part["phase"] == "learn"].pivot_table(index="episode", columns="joint",
                                                                values="mean_random")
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
        ek, states, actions, qv = (np.asarray(q[c]) for c in ("ek", "state", "action", "q"))
        n_eps = len(eps)
        # one matrix row per (episode, state), built for all episodes at once; columns past an episode's own
        # action count are -inf so they never win the argmax, and absent (state, action) pairs stay 0 as before
        new_row = np.ones(len(ek), bool)
        if len(ek):
            new_row[1:] = (ek[1:] != ek[:-1]) | (states[1:] != states[:-1])
        row_of = np.cumsum(new_row) - 1
        row_first = np.flatnonzero(new_row)
        row_ep, row_state = ek[row_first], states[row_first]
        n_act = np.zeros(n_eps, int)
        if len(ek):
            np.maximum.at(n_act, ek, actions + 1)
        width = int(n_act.max()) if n_eps else 0
        mat = np.zeros((len(row_first), width))
        mat[np.arange(width)[None, :] >= n_act[row_ep][:, None]] = -np.inf
        mat[row_of, actions] = qv
        best = mat.argmax(axis=1) if width else np.zeros(len(row_first), int)
        keep = np.ones(len(row_first), bool) if full_q else np.any(np.isfinite(mat) & (mat != 0.0), axis=1)
        row_lo = np.searchsorted(row_ep, np.arange(n_eps), "left")
        row_hi = np.searchsorted(row_ep, np.arange(n_eps), "right")
        kept_rows = np.flatnonzero(keep)
        kept_lo, kept_hi = np.searchsorted(kept_rows, row_lo), np.searchsorted(kept_rows, row_hi)
        kept_state = row_state[kept_rows].tolist()
        kept_mat = mat[kept_rows].tolist()
        kept_best = best[kept_rows].tolist()
        for k, e in enumerate(eps.itertuples()):
            na = int(n_act[k])
            n_states = int(row_hi[k] - row_lo[k])
            a, b = int(kept_lo[k]), int(kept_hi[k])
            facts = [("total reward", float(e.total_reward)), ("mean random value", _py(e.mean_random)),
                     ("total time (s, wall)", float(e.duration_s)), ("iterations", int(e.iterations)),
                     ("reached goal", bool(e.reached_goal)), ("states in Q matrix", n_states),
                     ("zero rows left out", n_states - (b - a))]
            header = ["state"] + [f"Q a{j}" for j in range(na)] + ["optimal action", "", "episode", ""]
            kinds = ["int"] + ["float"] * na + ["int", "text", "text", "float"]
            rows = []
            for r, i in enumerate(range(a, b)):
                rows.append([kept_state[i], *kept_mat[i][:na], kept_best[i], None,
                             *(facts[r] if r < len(facts) else (None, None))])
            for r in range(b - a, len(facts)):
                rows.append([None] * (na + 3) + list(facts[r]))
            w.table(e.sheet, header, kinds, rows)
        w.save()
    return w.sheets


def _letter(col: int) -> str:
    from openpyxl.utils import get_column_letter

    return get_column_letter(col)


def write_iterations(con, runs, path: pathlib.Path, max_rows: int = EXCEL_MAX_ROWS) -> list[str]:
    """Workbook 3: iterations to reach the target and durations per episode, with per-session charts."""
    from biplab.analysis.queries import episodes_frame

    with _Writer(path, max_rows) as w:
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
        w.save()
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
