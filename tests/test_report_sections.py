"""One report, several writers: `write_report_sections` replaces a writer's sections and keeps the others'."""

from cvts_mbs.io import markdown_sections, write_report_sections


def test_sections_are_replaced_in_place_and_others_kept(tmp_path):
    report = tmp_path / "REPORT.md"
    report.write_text("# Report\n\nold intro\n\n## 1. Paper\n\nold paper\n\n## 6. Contact\n\ncontact table\n")
    write_report_sections(report, "# Report\n\nnew intro\n\n## 1. Paper\n\nnew paper\n\n## 5. Time domain\n\nxc\n")
    assert [h for h, _ in markdown_sections(report.read_text())] == ["", "## 1. Paper", "## 6. Contact",
                                                                     "## 5. Time domain"]
    text = report.read_text()
    assert "new intro" in text and "new paper" in text and "contact table" in text and "old" not in text
    write_report_sections(report, "## 6. Contact\n\nnew table\n")          # a section alone keeps the head
    text = report.read_text()
    assert text.startswith("# Report\n\nnew intro\n") and "new table" in text and "contact table" not in text
    assert "new paper" in text and text.endswith("xc\n")
