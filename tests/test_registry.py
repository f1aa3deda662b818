"""The one policy registry: every name form, its errors, and what it builds."""

import pytest

from agents.registry import parse_policy
from controllers.policies import ConstantStiffness, Oracle, PaperAdaptive
from rehab_env.env import RehabArmEnv


def test_every_form_parses_and_builds_its_policy():
    env = RehabArmEnv()
    constant = parse_policy("constant:30").build(env)
    assert isinstance(constant, ConstantStiffness) and constant.k.tolist() == [30.0, 30.0]
    law = parse_policy("adaptive").build(env)
    assert isinstance(law, PaperAdaptive) and law.nonpositive == "literal"
    assert parse_policy("adaptive_kmax").build(env).nonpositive == "k_max"
    assert isinstance(parse_policy("oracle").build(env), Oracle)
    spec = parse_policy("adaptive:closed_loop")
    assert spec.env_kwargs == {"estimator": "closed_loop"}
    assert isinstance(spec.build(RehabArmEnv(**spec.env_kwargs)), PaperAdaptive)
    model = parse_policy("model:agents/models/sac")
    assert model.path is not None and (model.path / "model.zip").exists()


@pytest.mark.parametrize(
    "name, match",
    [
        ("fuzzy", "use one of constant:K"),
        ("constant:stiff", "constant:K needs a number"),
        ("adaptive:kalman", "estimator 'kalman' is unknown"),
        ("oracle:x", "takes no argument"),
        ("model:", "needs the run directory"),
        ("model:agents/models/nope", "no model.zip"),
        (3, "a policy name is a string"),
    ],
)
def test_bad_names_are_refused_naming_the_forms(name, match):
    with pytest.raises(ValueError, match=match):
        parse_policy(name)


def test_an_estimator_policy_refuses_an_env_with_another_estimator():
    with pytest.raises(ValueError, match="needs an environment with estimator='closed_loop'"):
        parse_policy("adaptive:closed_loop").build(RehabArmEnv())


def test_the_algorithm_table_is_the_one_the_cli_offers():
    from agents.config import ALGOS
    from agents.policy import ALGORITHMS

    assert tuple(ALGORITHMS) == ALGOS
