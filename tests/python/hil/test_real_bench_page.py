"""docs/real-bench.md and the HIL test that runs its commands (tests/hil/test_real_bench_doc.py)
agree: every command of the page is one the test exercises, in the page's order."""
import real_bench


def test_every_command_of_the_page_is_exercised():
    assert real_bench.page_commands() == list(real_bench.COMMANDS)
