//! pherl-pheromone: application-agnostic digital pheromones (stigmergy), thesis §4.2.
