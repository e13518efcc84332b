"""FastSpeciesSet against neat-python's own DefaultSpeciesSet, on populations evolved under random fitness."""

import copy
import itertools
import random

import neat
import pytest

from biflag.model.policies import load_config
from biflag.training.speciation import FastSpeciesSet, use_fast_speciation


class _Messages(neat.reporting.BaseReporter):
    def __init__(self):
        self.lines = []

    def info(self, msg):
        self.lines.append(msg)


def _twin(species_set):
    """A deep copy of a species set, its id counter included (neat-python's __getstate__ would advance it)."""
    nxt = next(species_set.indexer)
    species_set.indexer = None
    twin = copy.deepcopy(species_set)
    species_set.indexer, twin.indexer = itertools.count(nxt), itertools.count(nxt)
    return twin


@pytest.mark.parametrize("mode, seed", [("S", 3), ("N", 4)])
def test_same_species_as_neat_python_every_generation(mode, seed):
    """Each generation: neat-python's speciate and ours on copies of the same state give the same
    species, members (in order), representatives, next species id and distance report."""
    pop = neat.Population(load_config(mode), seed=seed)
    ours, theirs = _Messages(), _Messages()
    stock = neat.DefaultSpeciesSet.speciate
    checked = []

    def both(self, config, population, generation):
        twin = _twin(self)
        twin.__class__ = FastSpeciesSet
        twin.reporters = neat.reporting.ReporterSet()
        twin.reporters.add(ours)
        self.reporters.add(theirs)
        state = random.getstate()
        stock(self, config, population, generation)
        FastSpeciesSet.speciate(twin, config, population, generation)
        self.reporters.remove(theirs)
        assert random.getstate() == state
        assert twin.genome_to_species == self.genome_to_species
        assert sorted(twin.species) == sorted(self.species)
        for sid, s in self.species.items():
            assert twin.species[sid].representative.key == s.representative.key
            assert list(twin.species[sid].members) == list(s.members)
        assert next(_twin(twin).indexer) == next(_twin(self).indexer)
        checked.append(len(self.species))

    neat.DefaultSpeciesSet.speciate = both
    try:
        pop.run(lambda genomes, config: [setattr(g, "fitness", random.random()) for _, g in genomes], 60)
    finally:
        neat.DefaultSpeciesSet.speciate = stock
    assert len(checked) == 60 and max(checked) >= 5  # many species, so the comparison means something
    assert ours.lines == theirs.lines and len(ours.lines) == 60


def test_swapping_keeps_the_state_and_back():
    pop = neat.Population(load_config("S"), seed=1)
    species = dict(pop.species.species)
    use_fast_speciation(pop)
    assert type(pop.species) is FastSpeciesSet and pop.species.species == species
    use_fast_speciation(pop, fast=False)
    assert type(pop.species) is neat.DefaultSpeciesSet
