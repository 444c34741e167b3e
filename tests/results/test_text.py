"""Names from scenario files shown as text: on a terminal and in Markdown."""

from __future__ import annotations

from eospp.cli.options import terminal_safe as cli_terminal_safe
from eospp.results.text import markdown_text, terminal_safe


def test_markdown_text_keeps_a_name_on_its_line_and_opens_nothing() -> None:
    name = "a\n<script>x</script>\r| b | *c* _d_ `e` [f](g) ~~h~~ \\ & i-j.k"
    text = markdown_text(name)
    assert "\n" not in text and "\r" not in text and "<" not in text and ">" not in text
    assert text == ("a\\\\n&lt;script&gt;x&lt;/script&gt;\\\\r\\| b \\| \\*c\\* \\_d\\_ "
                    "\\`e\\` \\[f\\](g) \\~\\~h\\~\\~ \\\\ &amp; i-j.k")
    assert markdown_text("3d-city, planner eospp, seed 0, success") == \
        "3d-city, planner eospp, seed 0, success"  # an ordinary title reads as it is


def test_the_terminal_and_markdown_share_one_rule_for_non_printable_characters() -> None:
    assert cli_terminal_safe is terminal_safe
    assert markdown_text("\x1b[2J") == "\\\\x1b\\[2J"  # renders as \x1b[2J
