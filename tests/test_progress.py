"""Progress lines and the runs-done bar (landair_bringup.progress): no 'RTF nan', no empty '()',
a plain ETA line when the output is not a terminal, a tqdm bar when it is."""
import io
import math

from landair_bringup.progress import RunsProgress, mode_line, stamp


def test_an_unknown_real_time_factor_is_left_out():
    assert stamp(0.0, float('nan')) == '[    0.00 s sim]'
    assert stamp(0.0, None) == '[    0.00 s sim]'
    assert stamp(12.345, 0.456) == '[   12.35 s sim | RTF 0.46]'
    assert 'nan' not in mode_line(0.0, math.nan, 'STATIC').lower()


def test_a_mode_line_has_parentheses_only_with_a_reason():
    assert mode_line(1.0, 0.5, 'DRIVE') == '[    1.00 s sim | RTF 0.50] mode DRIVE'
    assert mode_line(1.0, 0.5, 'DRIVE', 'goal 1 DRIVE_TO') == (
        '[    1.00 s sim | RTF 0.50] mode DRIVE (goal 1 DRIVE_TO)')
    assert mode_line(1.0, 0.5, 'LANDING', '', 'tipped over').endswith(
        'mode LANDING FAULT: tipped over')


def test_plain_lines_with_an_eta_when_not_a_terminal():
    out = io.StringIO()
    bar = RunsProgress(3, stream=out)
    assert bar.bar is None
    bar.write('a line')
    bar.run_done('run-a: succeeded')
    bar.run_done()
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == 'a line'
    assert lines[1].startswith('run 1/3 done (run-a: succeeded), ') and ' ETA ' in lines[1]
    assert lines[2].startswith('run 2/3 done, ') and lines[2].endswith(' s')


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_tqdm_bar_on_a_terminal():
    out = _Terminal()
    bar = RunsProgress(2, stream=out)
    assert bar.bar is not None
    bar.write('above the bar')
    bar.run_done('r1')
    bar.run_done('r2')
    bar.close()
    text = out.getvalue()
    assert 'above the bar' in text and '2/2' in text and 'run 1/2 done' not in text
