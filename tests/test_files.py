"""The file helpers of pd_ilc._files."""

from __future__ import annotations

from pathlib import Path

import pytest

from pd_ilc._files import check_format
from pd_ilc.errors import HistoryFormatError

_STAMP = {"format": "pd-ilc-history", "format_version": 1}


def test_check_format_accepts_its_stamp():
    check_format(dict(_STAMP), Path("run.json"), "history", "pd-ilc-history", 1)


@pytest.mark.parametrize("document", [[], None, {"format": "pd-ilc-results"}, {}])
def test_check_format_names_the_file_and_the_format(document):
    with pytest.raises(
        HistoryFormatError,
        match=r"^run\.json is not a pd-ilc history \(no format 'pd-ilc-history'\)$",
    ):
        check_format(document, Path("run.json"), "history", "pd-ilc-history", 1)


def test_check_format_names_the_version_it_reads():
    document = {**_STAMP, "format_version": 2}
    with pytest.raises(
        HistoryFormatError,
        match=r"^manifest\.json has format version 2; this pd-ilc reads version 1$",
    ):
        check_format(document, Path("manifest.json"), "result manifest", "pd-ilc-history", 1)
