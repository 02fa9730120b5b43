"""The optional extra `field`: a missing library is one line naming the extra and the command that installs it."""

from __future__ import annotations

import sys

import pytest

from slambench.algorithms.extras import import_extra
from slambench.errors import SlambenchError


def test_an_installed_library_is_returned():
    assert import_extra("json", "json methods") is sys.modules["json"]


def test_a_missing_library_is_one_line_naming_the_methods_and_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "some_binding", None)
    with pytest.raises(SlambenchError) as error:
        import_extra("some_binding", "binding methods")
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith("the binding methods need the optional extra 'field'")
    assert 'pip install "slambench[field]"' in message and "import some_binding failed" in message
