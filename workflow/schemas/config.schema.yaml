$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Configuration of the ikrl workflow. Every key is documented here; unknown keys are
  errors (additionalProperties false), so a typo fails before any job runs.
type: object
additionalProperties: false
required: [name, mlflow]
properties:
  name:
    description: Config name. Results go to results/<name>/; tables record it.
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
  mlflow:
    type: object
    additionalProperties: false
    required: [experiment]
    properties:
      experiment:
        description: MLflow experiment that receives every run of this config.
        type: string
        minLength: 1
  kernels:
    description: >-
      Which CPU kernels compute the floats (docs/reproducibility.md). default: each library picks its
      fastest kernels for this CPU, so another CPU kind gives other last bits and other per-seed numbers.
      pinned: every job runs MKL on its one code path for every x86-64 CPU (MKL_CBWR=COMPATIBLE; slower).
    enum: [default, pinned]
    default: default
  env:
    description: >-
      The environment's rules (Table 9.1); evaluation plays by them too. The same keys, defaults and bounds
      as ikrl.env.EnvRules (tests/test_env.py keeps them equal).
    type: object
    additionalProperties: false
    default: {}
    properties:
      segment_length: {type: number, exclusiveMinimum: 0, default: 1.0}
      n_time_steps: {type: integer, minimum: 1, default: 400}
      epsilon: {type: number, exclusiveMinimum: 0, default: 0.1}
      bonus: {type: number, default: 0.0}
      normalize: {type: boolean, default: true}
  evaluation:
    description: The polar target grid of Table 6.1.
    type: object
    additionalProperties: false
    default: {}
    properties:
      grid_size: {description: "K of the K x K polar grid", type: integer, minimum: 1, default: 17}
  stats:
    description: Aggregation over seeds.
    type: object
    additionalProperties: false
    default: {}
    properties:
      confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
      n_resamples: {type: integer, minimum: 100, default: 10000}
      seed: {type: integer, minimum: 0, default: 0}
  solvers:
    description: Classical IK solvers evaluated as env policies (rows of Table 6.1).
    type: object
    additionalProperties: false
    default: {}
    properties:
      variants:
        type: array
        items: {enum: [ccd, fabrik, dls]}
        uniqueItems: true
        default: [ccd, fabrik, dls]
      n_joints:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        default: [2, 5, 10]
      budget_factor:
        description: Unconstrained solves get budget_factor * N iterations (thesis Fig. 6.1 uses 20).
        type: integer
        minimum: 1
        default: 20
  ccd_runtime:
    description: Fig. 4.6, CCD runtime per single target.
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_joints:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        default: [2, 5, 10, 15, 20]
      n_targets: {type: integer, minimum: 1, default: 200}
      seed: {type: integer, minimum: 0, default: 0}
  figures:
    type: object
    additionalProperties: false
    default: {}
    properties:
      trajectory_n_joints:
        description: N values for which Fig. 3.11 (CCD trajectory) is drawn.
        type: array
        items: {type: integer, minimum: 2}
        uniqueItems: true
        default: [2, 5, 10]
  sac:
    description: Soft Actor-Critic runs, one per (variant, N, seed); evaluated into Table 6.1.
    type: object
    additionalProperties: false
    default: {}
    properties:
      variants:
        description: >-
          SAC variants to train (ikrl.variants): baseline (plain actor), latent_2/4/8 and
          latent_imitation_4 (frozen VAE decoder), super_distance / super_imitation (frozen regressor).
          A latent variant needs its latent model in latent.experiments at each of its N.
          Not in the thesis: baseline_her, latent_4_her (goal relabelling), baseline_her_gamma0 /
          baseline_her_gamma05 (and gamma 0 / 0.5), baseline_her_gamma0_entropy_auto (and target
          entropy auto); baseline_her_gamma0_kinematic, baseline_kinematic (critics that also see the end
          effector the action leads to, SACConfig.critic_features); baseline_her_gamma0_learned (the same with
          the end effector predicted by a forward model learned from the replay data), baseline_her_gamma0_learned_angles
          (that model on cos and sin of the angles after the action, SACConfig.model_input); <row>_her_gamma0,
          <row>_her_gamma0_kinematic and <row>_her_gamma0_learned for each latent and supervised row (the sound
          agent's settings with that row's frozen model); the ablations of the thesis code's defects baseline_thesis_done,
          baseline_mean_acting; baseline_gamma0 / 05 / 09 (gamma 0, 0.5, 0.9); baseline_entropy_auto (target entropy auto). Each sets its SAC
          hyperparameters over sac.hyperparameters (ikrl.variants).
        type: array
        items:
          enum: [baseline, latent_2, latent_4, latent_8, latent_imitation_4, super_distance, super_imitation,
                 baseline_her, latent_4_her, baseline_her_gamma0, baseline_her_gamma05,
                 baseline_her_gamma0_entropy_auto, baseline_her_gamma0_kinematic, baseline_kinematic,
                 latent_2_her_gamma0, latent_4_her_gamma0, latent_8_her_gamma0, latent_imitation_4_her_gamma0,
                 super_distance_her_gamma0, super_imitation_her_gamma0,
                 latent_2_her_gamma0_kinematic, latent_4_her_gamma0_kinematic, latent_8_her_gamma0_kinematic,
                 latent_imitation_4_her_gamma0_kinematic, super_distance_her_gamma0_kinematic,
                 super_imitation_her_gamma0_kinematic, baseline_her_gamma0_learned,
                 latent_2_her_gamma0_learned, latent_4_her_gamma0_learned, latent_8_her_gamma0_learned,
                 latent_imitation_4_her_gamma0_learned, super_distance_her_gamma0_learned,
                 super_imitation_her_gamma0_learned, baseline_her_gamma0_learned_angles,
                 baseline_thesis_done,
                 baseline_mean_acting, baseline_gamma0, baseline_gamma05, baseline_gamma09, baseline_entropy_auto]
        uniqueItems: true
        default: []
      n_joints:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        default: [2, 5, 10]
      n_joints_by_variant:
        description: >-
          Per-variant N values instead of n_joints, e.g. {super_distance: [2, 5, 10]} (docs/thesis.md §6).
          null: none (an overlay's way to drop its base config's entries; --configfile merges keys); an entry
          null drops that one entry, e.g. {super_distance: null}.
        type: [object, "null"]
        default: {}
        additionalProperties:
          type: [array, "null"]
          items: {type: integer, minimum: 1}
          uniqueItems: true
      seeds:
        type: array
        items: {type: integer, minimum: 0}
        uniqueItems: true
        minItems: 1
        default: [0, 1, 2]
      seeds_per_job:
        description: >-
          Seeds trained together in one train_sac job (one population, ikrl.sac.population, batched
          in one process); null = all seeds of a (variant, N) in one job. A seed's results do not
          depend on which seeds share its job. Smaller values spread the seeds over more cluster jobs.
        type: [integer, "null"]
        minimum: 1
        default: null
      hyperparameters:
        description: >-
          Fields of ikrl.sac.SACConfig (Table 9.3 defaults; see its docstring). Checked against
          SACConfig when the workflow starts, so a typo fails before any job runs.
        type: object
        default: {}
      train_n_time_steps:
        description: Length of a training episode; null = env.n_time_steps (evaluation always uses env's).
        type: [integer, "null"]
        minimum: 1
        default: null
      by_n_joints:
        description: "Per-N overrides of hyperparameters, e.g. {10: {n_episodes: 600}}."
        type: object
        default: {}
        additionalProperties: {type: object}
      log_prob_last_episodes:
        description: Table 5.2 averages the policy log-probability over this many last episodes.
        type: integer
        minimum: 1
        default: 50
      checkpoint_interval:
        description: >-
          Every this many episodes (of its slowest seed) a train_sac job writes a resume state of its
          whole population (resume.pt in its first seed's output directory); a rerun after a kill
          continues from it. 0 = off.
        type: integer
        minimum: 0
        default: 0
      learning_curve:
        description: >-
          Evaluate each seed's policy on a polar grid while it trains, every `every` environment steps and at
          its last episode, on a `grid_size` x `grid_size` grid (default: evaluation.grid_size, whose last
          point is then Table 6.1's value), episodes of env.n_time_steps (ikrl.sac.learning_curve: two more history columns, and a
          solved-ratio-against-env-steps figure per training comparison). It changes nothing of the
          training. null = off.
        type: [object, "null"]
        default: null
        additionalProperties: false
        required: [every]
        properties:
          every: {type: integer, minimum: 1}
          grid_size: {type: integer, minimum: 1}
  datasets:
    description: TargetGaussian datasets of the latent models (Fig. 4.7, Sec. 4.5).
    type: object
    additionalProperties: false
    default: {}
    properties:
      sizes:
        type: object
        additionalProperties: false
        properties:
          train: {type: integer, minimum: 1, default: 10000}
          val: {type: integer, minimum: 1, default: 2000}
          test: {type: integer, minimum: 1, default: 1000}
        default: {train: 10000, val: 2000, test: 1000}
      std: {description: std of the target's distance from the end effector, type: number, exclusiveMinimum: 0, default: 0.2}
      truncation: {description: "0 = none; else the radius is redrawn above it", type: number, minimum: 0, default: 0.0}
      seed: {description: "one dataset per (N, target mode), drawn with this seed", type: integer, minimum: 0, default: 0}
  latent:
    description: Latent models (VAE / supervised), trained per (kind, loss, N, latent dim, seed).
    type: object
    additionalProperties: false
    default: {}
    properties:
      seeds:
        type: array
        items: {type: integer, minimum: 0}
        uniqueItems: true
        minItems: 1
        default: [0, 1, 2]
      experiments:
        description: "Groups of the grid (docs/thesis.md §6), e.g. {kind: vae, loss: distance, n_joints: [2, 5], latent_dims: [2, 4, 8]}."
        type: array
        default: []
        items:
          type: object
          additionalProperties: false
          required: [kind, loss, n_joints]
          properties:
            kind: {enum: [vae, supervised]}
            loss: {enum: [distance, imitation]}
            n_joints: {type: array, items: {type: integer, minimum: 1}, uniqueItems: true, minItems: 1}
            latent_dims:
              description: "The VAE's latent sizes: required for kind vae (checked by ikrl.grid), unused for supervised."
              type: array
              items: {type: integer, minimum: 1}
              uniqueItems: true
              minItems: 1
      selection_from:
        description: >-
          Another config's name, or a list of names: the latent variants freeze the latent models those
          configs' Table 5.1 (reports/<name>/table_5_1.csv, and the checkpoints it names) selected, reused
          instead of retrained; each variant at each N takes its model from the first listed table with a row
          for it. This config trains none of its own (latent.experiments empty). Checked before any job: the
          tables exist, one has a row for every latent variant and N, and each checkpoint is of that model
          and this arm.
        oneOf:
          - {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
          - type: array
            items: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
            minItems: 1
          - {type: "null"}
        default: null
      hyperparameters:
        description: >-
          ikrl.latent.LatentConfig fields per kind, over the thesis's (Table 9.2; supervised lr 0.0015 and
          3001 epochs); checked when the workflow starts. E.g. features: raw (Table 4.1's inputs) or
          relative (target - ee, cos q, sin q; docs/latent-models.md).
        type: object
        additionalProperties: false
        default: {vae: {}, supervised: {}}
        properties:
          vae: {type: object, default: {}}
          supervised: {type: object, default: {}}
      checkpoint_interval:
        description: >-
          Every this many epochs a train_latent job writes a resume state (resume.pt beside its
          checkpoints); a rerun after a kill continues from it. 0 = off.
        type: integer
        minimum: 0
        default: 0
      batching:
        description: >-
          How a train_latent job trains its seeds: stacked (one batched computation; fastest where the
          models are small) or sequential (one seed after another in the same process; faster at the
          thesis's batch of 2,096, most of all in bfloat16). The same weights either way.
        enum: [stacked, sequential]
        default: stacked
