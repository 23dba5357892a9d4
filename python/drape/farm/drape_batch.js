// Flamenco job type "drape-batch": a Drape shot list baked and rendered on a Flamenco farm.
// Drape plans the tasks (python -m drape batch SHOTS --flamenco-job FILE puts the plan in the
// job's settings); this script only turns that plan into Flamenco tasks, each of which runs
// `python -m drape batch SHOTS --task ID` on a worker, and their dependencies.
// Install: copy into the "scripts" folder beside flamenco-manager (the add-on's Drape panel,
// Farm, writes it there). Workers need Drape's Python and the shot list's paths.

const JOB_TYPE = {
  label: "Drape Batch",
  description: "Bake latent dynamics and render Drape avatars for every shot of a shot list",
  settings: [
    { key: "shots", type: "string", subtype: "file_path", required: true,
      description: "The shot list (.toml or .json), at a path every worker sees" },
    { key: "python", type: "string", default: "python3", required: true,
      description: "A Python on the workers that can import drape (Drape's .venv)" },
    { key: "plan", type: "string", required: true, visible: "hidden",
      description: "The task graph, from python -m drape batch SHOTS --flamenco-job FILE" },
  ],
};

function compileJob(job) {
  const settings = job.settings;
  let plan;
  try {
    plan = JSON.parse(settings.plan);
  } catch (e) {
    throw "drape-batch: the job's plan is not JSON (" + e + "); make the job with drape batch --flamenco-job";
  }
  if (!plan.tasks || plan.tasks.length === 0) {
    throw "drape-batch: the plan has no tasks";
  }
  const byId = {};
  for (const t of plan.tasks) {
    const task = author.Task(t.id, "misc");
    task.addCommand(author.Command("exec", {
      exe: settings.python,
      args: ["-m", "drape", "batch", settings.shots, "--task", t.id],
    }));
    for (const id of t.after) {
      if (!(id in byId)) {
        throw "drape-batch: task " + t.id + " waits for " + id + ", which comes later or not at all";
      }
      task.addDependency(byId[id]);
    }
    byId[t.id] = task;
    job.addTask(task);
  }
}
