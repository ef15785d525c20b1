"""docs/parameters.md is what the declarations print (regenerate it when one changes)."""

from uam_experiments.parameter_docs import parameter_docs

from conftest import REPO


def test_docs_parameters_md_matches_the_declarations():
    path = REPO / "docs" / "parameters.md"
    assert path.read_text() == parameter_docs(), (
        "docs/parameters.md is out of date: python -m uam_experiments.parameter_docs "
        "> docs/parameters.md")
