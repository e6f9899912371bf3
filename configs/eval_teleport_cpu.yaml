# configs/eval_cpu.yaml's camera with the paper's move rule: the drone is teleported to each pose, and only
# the new pose is checked against the building and the ground (collision.check: pose). The rule the box
# policy (configs/train_box_cpu.yaml) trains with; the baselines are evaluated with it too, so that its
# comparison table holds one rule.
base: eval_cpu.yaml
collision: {check: pose}
