"""What the dynamics' three gains do (paper §4.2), in one place for the CLI's help, the add-on's
tooltips and the docs; docs/dynamics-evaluation.md ("Stability") has the figures behind it. The
stability and the limits hold for models train-dynamics writes (the implicit spring-damper, a
latent radius and a pose-force range; ARCHITECTURE.md, "Latent dynamics")."""

HELP = {
    "stiffness": "Gain on the spring that pulls the latent back to rest. 1 is as trained; above 1 the cloth "
                 "swings less far and returns sooner (10 holds it near rest); 0 leaves nothing pulling it back, "
                 "so it drifts with the motion and stays where it ends up. Stable at any value in models Drape trains.",
    "damping": "Gain on the damping that slows the latent. 1 is as trained; above 1 swings die out sooner; 0 lets "
               "the cloth swing on with the spring alone; with the spring at 0 too, nothing slows or holds it "
               "and it rides at the edge of what training covered (models Drape trains keep the latent within "
               "1.25 times the farthest a training latent went).",
    "pose_response": "Gain on the force the body's motion puts on the cloth. 1 is as trained; 0 the cloth ignores "
                     "the motion; above 1 it reacts more strongly. Beyond what training saw, models Drape trains limit "
                     "the force softly (to at most twice the largest trained force, times this gain).",
}
