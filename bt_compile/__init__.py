"""bt_compile: BehaviorTree.CPP XML -> validated, fixed-size JAX tick programs."""
