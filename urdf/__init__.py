"""URDFs shipped with graspin (the seed's fingers, composite hands), installed as graspin.urdf."""
