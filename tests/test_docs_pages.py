"""nbv docs: study pages and the README's tables rendered from the records, and --check against the committed."""

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.reporting import docs
from nbvtai.reporting.docs import README_BLOCK_END, Records, read_training, render_readme, render_template

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
REPORTS = "tests/fixtures/reports/"
"""The hand-made reports of tests/test_tables.py, relative to the repository root (4 views, two chalets and a
ring; uniform-hemisphere and greedy-ig with seed 0, random with seeds 0 and 1)."""
runner = CliRunner()


def _render(text: str) -> str:
    return render_template(text, Records(ROOT), "test")


def _report(name: str) -> dict:
    return Records(ROOT).report(REPORTS + f"{name}.json")


def test_report_figures_are_the_hand_computed_ones():
    uniform, greedy, random = (_report(n) for n in ("uniform-hemisphere", "greedy-ig", "random"))
    assert docs.report_mean(uniform, "auc") == pytest.approx(100 * (0.6 + 0.6 + 0.425) / 3)
    assert docs.report_mean(greedy, "path_length_m") == pytest.approx(130.0)  # metres, not percent
    # The ring's episode ended after 3 views: its last coverage counts for view 4.
    assert docs.mean_curve(uniform) == pytest.approx([20.0, 50.0, 70.0, 100 * 2.3 / 3])
    assert docs.coverage_at(uniform, 2, scene="house_chalet_0001") == pytest.approx(60.0)
    assert docs.view_reaching(uniform, 60) == 3 and docs.view_reaching(uniform, 75) == 4
    with pytest.raises(ValueError, match="never reaches 80"):
        docs.view_reaching(uniform, 80)
    # greedy-ig beats uniform-hemisphere on the first chalet (0.725 > 0.6) and the ring (0.65 > 0.425).
    assert docs.wins(greedy, uniform) == 2 and docs.wins(uniform, greedy) == 1
    assert docs.scene_means(random)["house_chalet_0000"] == pytest.approx(100 * (0.25 + 0.375) / 2)
    assert docs.scene_count(random) == 3
    assert docs.category_mean(random, "chalet") == pytest.approx(27.5)
    assert docs.kind_mean(greedy, "house") == pytest.approx(60.0)
    assert docs.kind_mean(greedy, "object", "final_coverage") == pytest.approx(90.0)
    assert docs.categories(greedy) == ["chalet", "ring"] and docs.categories(greedy, "object") == ["ring"]
    assert docs.hardest_category(uniform) == "ring" and docs.hardest_category(greedy) == "chalet"
    assert docs.leads(greedy, uniform, ["chalet", "ring"]) == 1  # level on the chalets (60 and 60), ahead on the ring
    assert docs.seconds_per_view(uniform) == pytest.approx(6.0 / 3)


def test_a_training_record_reads_its_evaluations_and_every_log_segment():
    record = read_training(FIXTURES / "training")
    assert record.evaluations[1] == (100, pytest.approx(85.0), pytest.approx(93.0))
    # Two segments: 200 steps in 60 s before the resume, then to 300 steps in another 60 s.
    assert record.segments == ((200, 60.0), (300, 60.0))
    assert (record.steps, record.wall_s, record.steps_per_s) == (300, 120.0, pytest.approx(2.5))
    assert record.best_step() == 200 and record.best_step(until=100) == 100
    assert record.auc(300) == pytest.approx(86.0) and record.fcr(300) == pytest.approx(96.0)
    with pytest.raises(ValueError, match="no periodic evaluation at step 50"):
        record.auc(50)
    with pytest.raises(ValueError, match=r"eval\.csv: no such file"):
        read_training(FIXTURES / "reports")


def test_formatting_filters_and_the_direction_word():
    assert docs.fixed(1.005, 1) == "1.0" and docs.fixed(-0.001, 2) == "0.00" and docs.fixed(-0.5, 1) == "-0.5"
    assert docs.thousands(614400) == "614,400" and docs.minutes(90.0 * 60 + 20) == 90
    assert docs.word(0.3, "above", "below") == "above" and docs.word(-0.3, "above", "below") == "below"
    with pytest.raises(ValueError, match="no direction"):
        docs.word(0.0, "above", "below")
    assert docs.periodic_table([100, 2000], [("a %", [1.0, 2.5])]).splitlines() == [
        "| env steps | 100 | 2,000 |", "|---|---|---|", "| a % | 1.00 | 2.50 |"]  # fmt: skip


def test_placeholders_render_the_hand_computed_figures_and_words():
    text = (
        '{% set g, u = "' + REPORTS + 'greedy-ig.json", "' + REPORTS + 'uniform-hemisphere.json" %}'
        "{{ auc(g) | fixed(2) }} {{ fcr(u) | fixed(1) }} {{ wins(g, u) }}/{{ scene_count(g) }} "
        "{{ (auc(g) - auc(u)) | abs | fixed(1) }} {{ (auc(g) - auc(u)) | word('above', 'below') }} "
        "{{ view_reaching(u, 60) }} {{ category_mean(u, 'ring') | fixed(1) }} "
        '{{ report_count("' + REPORTS + '*.json") }} {{ hardest_for("ring", "' + REPORTS + '*.json") }} '
        '{{ training("tests/fixtures/training").steps | thousands }} '
        '{{ experiment_mean("tests/fixtures/experiment_table.json", "large", "auc", "test") | fixed(1) }}'
    )
    # 61.67 - 54.17 = 7.5 points above; random's hardest is its ring (20 < 27.5), as uniform-hemisphere's.
    assert _render(text) == "61.67 76.7 2/3 7.5 above 3 42.5 3 2 300 65.0"
    table = _render('{{ table("' + REPORTS + '*.json") }}').splitlines()
    assert [row.split(" | ")[0] for row in table[2:]] == ["| random (2 seeds)", "| uniform-hemisphere", "| greedy-ig"]
    assert _render('{{ by_category("' + REPORTS + 'greedy-ig.json") }}').splitlines()[2] == (
        "| greedy-ig | 60.00 | 65.00 | 61.67 |"
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # Paths that do not exist on purpose (written so that tests/test_docs.py does not read them as citations).
        (f"{{{{ auc('{FIXTURES}/gone.json') }}}}", r"gone\.json: no such report"),
        (f"{{{{ table('{FIXTURES}/none/*.json') }}}}", r"none/\*\.json: no file matches"),
        ("{{ nothing_of_that_name() }}", "UndefinedError"),
        ("{{ auc(", r"^test:1: "),
    ],
)
def test_a_bad_placeholder_is_one_error_naming_the_template(text, message):
    with pytest.raises(ValueError, match=message):
        _render(text)


def _study_root(tmp_path: Path) -> Path:
    """A repository root in ``tmp_path`` with one template, its reports and a README with one generated block."""
    shutil.copytree(FIXTURES / "reports", tmp_path / "results")
    (tmp_path / "results" / "pages").mkdir()
    (tmp_path / "results" / "pages" / "study.md").write_text(
        "# A study\n\n{{ table('results/*.json') }}\n\n"
        "{% set gap = auc('results/greedy-ig.json') - auc('results/uniform-hemisphere.json') %}"
        "greedy-ig is {{ gap | abs | fixed(2) }} points {{ gap | word('above', 'below') }}.\n"
    )
    (tmp_path / "README.md").write_text(
        "# title\n\n<!-- generated by `nbv docs` from {{ table('results/greedy-ig.json') }}: edit the records -->\n"
        f"stale\n{README_BLOCK_END}\nafter\n"
    )
    return tmp_path


def test_nbv_docs_writes_the_pages_then_check_passes_and_a_planted_change_fails(tmp_path):
    root = _study_root(tmp_path)
    assert runner.invoke(app, ["docs", "--check", "--root", str(root)]).exit_code == 1  # nothing rendered yet
    result = runner.invoke(app, ["docs", "--root", str(root)])
    assert result.exit_code == 0, result.output
    page = (root / "docs" / "studies" / "study.md").read_text()
    assert page.startswith(f"<!-- generated by `nbv docs` from {docs.PAGE_TEMPLATES / 'study.md'}")
    assert "greedy-ig is 7.50 points above." in page
    readme = (root / "README.md").read_text()
    assert "stale" not in readme and "| greedy-ig | 61.67 | 83.33 | 0.030 | 130 |" in readme
    assert readme.endswith(f"{README_BLOCK_END}\nafter\n")
    assert runner.invoke(app, ["docs", "--check", "--root", str(root)]).exit_code == 0

    # A changed number in a report: greedy-ig's mean AUC from 61.67 % to 51.67 % turns the word too.
    report = root / "results" / "greedy-ig.json"
    report.write_text(report.read_text().replace('"mean": 0.6166666666666667', '"mean": 0.5166666666666667'))
    result = runner.invoke(app, ["docs", "--check", "--root", str(root)])
    assert result.exit_code == 1
    assert f"{docs.STUDY_PAGES / 'study.md'} differs" in result.output and "README.md differs" in result.output
    assert "+greedy-ig is 2.50 points below." in result.output and "-greedy-ig is 7.50 points above." in result.output


def test_check_names_a_page_whose_template_is_gone_and_a_block_without_its_end(tmp_path):
    root = _study_root(tmp_path)
    assert runner.invoke(app, ["docs", "--root", str(root)]).exit_code == 0
    (root / "results" / "pages" / "study.md").unlink()
    result = runner.invoke(app, ["docs", "--check", "--root", str(root)])
    assert result.exit_code == 1 and "which is gone" in result.output
    with pytest.raises(ValueError, match=r"README\.md:1: a generated block without its end line"):
        render_readme("<!-- generated by `nbv docs` from {{ table('results/*.json') }}: edit the records -->\n", root)


def test_the_committed_pages_and_readme_are_what_the_records_give():
    result = runner.invoke(app, ["docs", "--check", "--root", str(ROOT)])
    assert result.exit_code == 0, result.output
    templates = sorted(p.name for p in (ROOT / "results" / "pages").glob("*.md"))
    index = (ROOT / "docs" / "studies" / "index.md").read_text()
    assert templates and all(f"]({name})" in index for name in templates)  # every study page is listed


def test_the_best_policy_leaves_out_the_planners_that_read_the_ground_truth(tmp_path):
    from nbvtai.reporting.reports import read_report, write_report

    folder = tmp_path / "reports"
    for name in ("uniform-hemisphere", "greedy-ig", "random"):
        report = read_report(ROOT / REPORTS / f"{name}.json")
        if name == "greedy-ig":  # the best AUC of the three, now under a privileged planner's name
            report["policy"] = "oracle-beam"
        write_report(report, folder / f"{name}.json")
    assert render_template('{{ best_policy("' + REPORTS + '*.json") }}', Records(ROOT), "test") == "greedy-ig"
    assert render_template('{{ best_policy("reports/*.json") }}', Records(tmp_path), "test") == "uniform-hemisphere"
