"""What a grain-size description is and says: distributions to sample a packing from
(:mod:`.distributions`), one measured sample and its statistics (:mod:`.sample`, :mod:`.statistics`), the
paper's size classes (:mod:`.classes`), the empirical porosity predictors (:mod:`.predictors`), scale-free
descriptors (:mod:`.descriptors`) and hydraulic conductivity (:mod:`.conductivity`)."""
