"""Measuring a packing: cross-sections (:mod:`.sections`, eqs 5-10), slab volumes and bulk porosity
(:mod:`.slabs`), quick bed measures (:mod:`.bed`), fine-sediment infiltration (:mod:`.infiltration`),
scores (:mod:`.metrics`) and exact synthetic packings to test them against (:mod:`.synthetic`)."""
