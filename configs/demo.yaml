# Settings of `lgpjax demo` (lgpjax.lgp.demo.DemoConfig); command-line flags override them.
max_skeletons: 32   # skeletons enumerated and ranked per segment
limit: null         # only the first N segments (null: all 63)
seed: 0             # seed of the default synthetic dataset
