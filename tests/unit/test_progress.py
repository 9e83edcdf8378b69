"""Progress a log can see (base.progress): a line a stage with the elapsed time and an estimate
when the stream is not a terminal; the solvers' 'inaccurate' warnings counted and said once."""

import io
import re
import warnings

from hssv_casadi.base.progress import Stages, solver_note_lines, solver_warnings_rechecked


def test_a_log_gets_a_line_a_stage_with_an_estimate():
    buf = io.StringIO()
    st = Stages("reproduce", 3, stream=buf)
    for name in ("headline", "roa", "mpc"):
        st.start(name)
        st.end(name)
    st.close()
    lines = buf.getvalue().splitlines()
    assert lines[0] == "reproduce: headline [1/3] ..."
    assert re.fullmatch(r"reproduce: headline done in \d+ s \[1/3, elapsed \d+ s, about \d+ s "
                        r"left\]", lines[1]), lines[1]
    assert lines[-1].startswith("reproduce: mpc done in") and "left" not in lines[-1]
    silent = io.StringIO()
    st = Stages("x", 1, show=False, stream=silent)
    st.start("a")
    st.end("a")
    assert silent.getvalue() == ""


def test_inaccurate_solver_warnings_are_counted_and_said_once():
    solver_note_lines()                     # forget earlier ones
    with warnings.catch_warnings(record=True) as passed:
        warnings.simplefilter("always")
        for _ in range(3):
            with solver_warnings_rechecked("saturation LMI"):
                warnings.warn("Solution may be inaccurate. Try another solver", UserWarning)
        with solver_warnings_rechecked("saturation LMI"):
            warnings.warn("something else", UserWarning)
    assert [str(w.message) for w in passed] == ["something else"]
    notes = solver_note_lines()
    assert len(notes) == 1 and notes[0].startswith("3 saturation LMI solves ended 'inaccurate'")
    assert "re-checked in numpy" in notes[0] and solver_note_lines() == []
