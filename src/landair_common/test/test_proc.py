"""The /proc readers of landair_common.process (the orchestration's session scan and the tests'
process checks are built on them)."""
import os

from landair_common.process import proc_text, proc_texts, stat_fields


def test_stat_fields_start_after_the_command_name_whatever_it_holds():
    assert stat_fields('42 (a) b (c)) S 1 42 42 0') == ['S', '1', '42', '42', '0']


def test_this_process_is_read_and_listed():
    pid = os.getpid()
    stat = proc_text(pid, 'stat')
    state, ppid, _, session = stat_fields(stat)[:4]
    assert state != 'Z' and int(ppid) == os.getppid() and int(session) == os.getsid(0)
    assert dict(proc_texts('stat'))[pid].startswith(f'{pid} (')
    assert proc_text(pid, 'cmdline')


def test_an_unreadable_file_is_none_and_left_out():
    assert proc_text(os.getpid(), 'no-such-file') is None
    assert not list(proc_texts('no-such-file'))
