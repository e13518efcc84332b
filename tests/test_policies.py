import json
import math

import neat
import numpy as np
import pytest

from biflag.model.policies import (
    OUTPUTS,
    GenomeCompiler,
    check_mode,
    compile_genome,
    compile_network,
    forces_at,
    load_config,
    phenotype,
    sign_policy,
)
from biflag.model.reference import evolved_genomes
from biflag.storage import config_text, genome_from_dict, genome_to_dict

F_MAX = 10.0


def _compiled_forces(policy, lengths):
    return forces_at(policy, F_MAX, np.asarray(lengths))


@pytest.fixture(scope="module")
def sensed_evolved() -> dict[str, tuple[list[neat.DefaultGenome], neat.Config]]:
    """Per mode, randomly evolved genomes of 5 inputs: the arm lengths and a sensor's two."""
    return {mode: evolved_genomes(mode, 40, seed=3, inputs=5) for mode in ("S", "N")}


@pytest.mark.parametrize("mode", ["S", "N"])
@pytest.mark.parametrize("sensed", [False, True])
def test_compiled_network_equals_neat_python_activate(evolved, sensed_evolved, rng, mode, sensed):
    genomes, config = (sensed_evolved if sensed else evolved)[mode]
    inputs = config.genome_config.num_inputs
    hidden = [len(g.nodes) - OUTPUTS[mode] for g in genomes]
    disabled = sum(not c.enabled for g in genomes for c in g.connections.values())
    assert max(hidden) >= 2 and disabled > 0  # the sample really has structure to get wrong
    assert inputs == (5 if sensed else 3)
    for genome in genomes:
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        policy = compile_genome(genome, config, mode)
        assert policy.inputs == inputs
        for x in np.hstack([rng.uniform(2, 25, size=(20, 3)), rng.uniform(-1, 1, size=(20, inputs - 3))]):
            out = net.activate(list(x))
            expected = F_MAX * np.array(out if mode == "N" else [out[0], out[0], out[1]])
            np.testing.assert_allclose(_compiled_forces(policy, x), expected, rtol=0, atol=1e-12)


def test_a_sensed_config_says_its_inputs_so_that_neat_python_rebuilds_it(tmp_path):
    (tmp_path / "config.ini").write_text(config_text(load_config("N", inputs=5)))
    again = load_config("N", path=tmp_path / "config.ini")
    assert "num_inputs                         = 5" in config_text(again)
    assert again.genome_config.input_keys == [-1, -2, -3, -4, -5]


def test_inputs_beyond_the_lanes_slots_are_refused():
    with pytest.raises(ValueError, match="a network has 3 to 5 inputs"):
        load_config("N", inputs=6)
    with pytest.raises(ValueError, match="reads 3 inputs, got an array of shape"):
        forces_at(sign_policy(-5.0, 8.0, 1.5), F_MAX, np.zeros((4, 5)))


def test_dangling_nodes_and_unreachable_outputs(evolved):
    """A hidden node feeding nothing is pruned; an output with no inputs is tanh(bias)."""
    genomes, config = evolved["N"]
    data = genome_to_dict(genomes[0])
    data["nodes"] += [{"key": 999, "bias": 3.0, "response": 1.0, "activation": "tanh", "aggregation": "sum"}]
    data["connections"] = [c for c in data["connections"] if c["out"] != 2]
    data["connections"].append({"in": -1, "out": 999, "weight": 1.0, "enabled": True, "innovation": 10**6})
    genome = genome_from_dict(data)
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    lengths = [9.0, 9.5, 7.0]
    np.testing.assert_allclose(_compiled_forces(compile_genome(genome, config, "N"), lengths),
                               F_MAX * np.array(net.activate(lengths)), atol=1e-12)
    bias = genome.nodes[2].bias
    assert _compiled_forces(compile_genome(genome, config, "N"), lengths)[2] == pytest.approx(
        F_MAX * np.tanh(np.clip(2.5 * bias, -60, 60)))


def test_neat_tanh_matches_neat_python_and_saturates_exactly():
    """One node, output = tanh_activation(l12), evaluated at many l12 side by side (lanes)."""
    from neat.activations import tanh_activation
    from neat.aggregations import sum_aggregation

    node = [(0, tanh_activation, sum_aggregation, 0.0, 1.0, [(-1, 1.0)])]
    net = neat.nn.FeedForwardNetwork([-1, -2, -3], [0, 1], node)
    z = np.linspace(-30, 30, 20001)
    lengths = np.stack([z, z, z], axis=-1)
    forces = forces_at(compile_network(net, "S"), 1.0, lengths)
    np.testing.assert_allclose(forces[:, 0], [tanh_activation(x) for x in z], rtol=0, atol=5e-16)
    assert np.all(forces[:, 2] == 0.0)  # the output no node computes is neat-python's 0.0
    for x in np.linspace(20.0, 60.0, 200):  # where the kernel skips exp, the formula gives exactly 1
        e = math.exp(-2 * x)
        assert (1 - e) / (1 + e) == 1.0


def test_sign_policy_follows_the_paper_in_our_convention():
    pol = sign_policy(l_a=-5.0, l_b=8.0, c_a=1.5)
    # l23 - c_a l12 - l_a = 4 - 15 + 5 < 0 -> body arms extend; l12 = 10 > l_b -> f23 extends
    assert list(_compiled_forces(pol, [10.0, 10.0, 4.0])) == [F_MAX, F_MAX, F_MAX]
    # l23 - c_a l12 - l_a = 14 - 10.5 + 5 > 0 -> contract; l12 = 7 < l_b -> f23 contracts
    assert list(_compiled_forces(pol, [7.0, 7.0, 14.0])) == [-F_MAX, -F_MAX, -F_MAX]
    with pytest.raises(ValueError, match="finite"):
        sign_policy(float("nan"), 1.0, 1.0)


def test_mode_and_output_count_must_agree(evolved):
    genomes, config = evolved["N"]
    with pytest.raises(ValueError, match="mode S needs 3 inputs and 2 outputs"):
        compile_network(neat.nn.FeedForwardNetwork.create(genomes[0], config), "S")
    with pytest.raises(ValueError, match="unknown mode"):
        compile_genome(genomes[0], config, "X")


def test_genome_json_round_trip_is_exact(evolved):
    genomes, config = evolved["N"]
    for genome in genomes:
        back = genome_from_dict(json.loads(json.dumps(genome_to_dict(genome))))
        assert genome_to_dict(back) == genome_to_dict(genome)
        assert back.distance(genome, config.genome_config) == 0.0


@pytest.mark.parametrize("mode", ["S", "N"])
def test_phenotype_is_neat_pythons_network(evolved, mode):
    """The same node_evals as FeedForwardNetwork.create (node order, links in order, the same floats),
    with the layers computed afresh and looked up again."""
    genomes, config = evolved[mode]
    layers = {}
    for genome in genomes + genomes:
        ours, theirs = phenotype(genome, config, layers), neat.nn.FeedForwardNetwork.create(genome, config)
        assert ours.node_evals == theirs.node_evals
        assert (ours.input_nodes, ours.output_nodes) == (theirs.input_nodes, theirs.output_nodes)
    assert len(layers) < len(genomes)  # some genomes share a topology: the lookup was exercised


@pytest.mark.parametrize("mode", ["S", "N"])
def test_genome_compiler_gives_compile_genomes_policies(evolved, mode):
    """Over overlapping "generations" (reused policies and layers) the arrays equal compile_genome's."""
    genomes, config = evolved[mode]
    compiler = GenomeCompiler(config, mode)
    for start in range(0, len(genomes) - 20, 15):
        batch = genomes[start:start + 30]
        for genome, policy in zip(batch, compiler(batch)):
            expected = compile_genome(genome, config, mode)
            assert policy.kind == expected.kind
            assert np.array_equal(policy.ints, expected.ints) and np.array_equal(policy.floats, expected.floats)


@pytest.mark.parametrize("mode", ["X", "s", ["S"], None, 1])
def test_check_mode_names_anything_but_S_or_N(mode):
    with pytest.raises(ValueError, match="unknown mode"):
        check_mode(mode)
