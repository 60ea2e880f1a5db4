"""URDFs shipped with graspin (the seed's fingers and composite hands), installed as graspin.urdf."""
