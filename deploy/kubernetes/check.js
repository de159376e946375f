// Offline checks of the manifests (run by check.sh): every file parses as
// YAML, every document's apiVersion/kind is known and the object validates
// against that kind's schema (npm kubernetes-models), plus gtgen's own rules
// (one coordinator replica, grace periods that cover the stop behaviour,
// gRPC probes, the token from the Secret). Exit 1 listing every problem.
// Unknown fields are NOT caught (kubernetes-models ignores them).
"use strict";
const fs = require("fs");
const path = require("path");
const YAML = require("yaml");
const models = {
  "v1/Secret": require("kubernetes-models/v1/Secret").Secret,
  "v1/Service": require("kubernetes-models/v1/Service").Service,
  "apps/v1/StatefulSet": require("kubernetes-models/apps/v1/StatefulSet").StatefulSet,
  "apps/v1/Deployment": require("kubernetes-models/apps/v1/Deployment").Deployment,
};

const problems = [];
const objects = [];
for (const file of process.argv.slice(2)) {
  const docs = YAML.parseAllDocuments(fs.readFileSync(file, "utf8"));
  docs.forEach((doc, i) => {
    const where = `${path.basename(file)} document ${i + 1}`;
    if (doc.errors.length) {
      for (const e of doc.errors) problems.push(`${where}: YAML: ${e.message}`);
      return;
    }
    const obj = doc.toJS();
    if (obj === null) return;
    const key = `${obj.apiVersion}/${obj.kind}`;
    const Model = models[key];
    if (!Model) {
      problems.push(`${where}: apiVersion/kind ${key}: not one this check knows`);
      return;
    }
    try {
      new Model(obj).validate();
    } catch (e) {
      const details = (e.errors || []).map((x) => `${x.instancePath} ${x.message}`).join("; ");
      problems.push(`${where} (${key} ${obj.metadata && obj.metadata.name}): ${details || e.message}`);
      return;
    }
    objects.push({ where, key, obj });
  });
}

// gtgen's rules.
const find = (key, name) => objects.find((o) => o.key === key && o.obj.metadata.name === name);
const flag = (container, name) => {
  const all = [...(container.command || []), ...(container.args || [])];
  const a = all.find((x) => x.startsWith(`--${name}=`));
  return a === undefined ? undefined : a.slice(name.length + 3);
};
const coordinator = find("apps/v1/StatefulSet", "gtgen-coordinator");
const worker = find("apps/v1/Deployment", "gtgen-worker");
const service = find("v1/Service", "gtgen-coordinator");
const secret = find("v1/Secret", "gtgen-token");
if (!coordinator) problems.push("no StatefulSet gtgen-coordinator");
if (!worker) problems.push("no Deployment gtgen-worker");
if (!service) problems.push("no Service gtgen-coordinator");
if (!secret) problems.push("no Secret gtgen-token");
const usesSecret = (pod) =>
  (pod.volumes || []).some((v) => v.secret && v.secret.secretName === "gtgen-token");
if (coordinator) {
  const s = coordinator.obj.spec;
  const pod = s.template.spec;
  const c = pod.containers[0];
  if (s.replicas !== 1) problems.push(`coordinator: replicas ${s.replicas}: must be 1 (one coordinator per database)`);
  if (!(s.volumeClaimTemplates || []).some((v) => v.metadata.name === "data")) {
    problems.push("coordinator: no volumeClaimTemplate 'data' for the SQLite file");
  }
  const db = flag(c, "db") || "";
  const mounts = (c.volumeMounts || []).filter((m) => m.name === "data");
  if (!mounts.some((m) => db.startsWith(m.mountPath + "/"))) {
    problems.push(`coordinator: --db=${db} is not on the 'data' volume`);
  }
  for (const p of ["startupProbe", "readinessProbe", "livenessProbe"]) {
    if (!c[p] || !c[p].grpc) problems.push(`coordinator: ${p}: not a grpc probe`);
  }
  const drainMs = Number(flag(c, "drain-ms") || 0);
  if (!(drainMs > 0)) problems.push("coordinator: --drain-ms not set (leased tasks would wait for lease expiry)");
  if (!(pod.terminationGracePeriodSeconds * 1000 > drainMs)) {
    problems.push(`coordinator: terminationGracePeriodSeconds ${pod.terminationGracePeriodSeconds} s does not cover --drain-ms=${drainMs}`);
  }
  if (flag(c, "token-file") === undefined || !usesSecret(pod)) problems.push("coordinator: token not from the Secret");
  if (service) {
    const port = service.obj.spec.ports[0];
    const cport = c.ports.find((p) => p.name === port.targetPort || p.containerPort === port.targetPort);
    if (!cport) problems.push(`service: targetPort ${port.targetPort} is no container port of the coordinator`);
    const sel = service.obj.spec.selector;
    const labels = coordinator.obj.spec.template.metadata.labels;
    for (const k of Object.keys(sel)) {
      if (labels[k] !== sel[k]) problems.push(`service: selector ${k}=${sel[k]} does not match the coordinator pods`);
    }
  }
}
if (worker) {
  const pod = worker.obj.spec.template.spec;
  const c = pod.containers[0];
  const grace = Number(flag(c, "stop-grace-s") || 20);
  // The stop grace, then the give-back calls (5 s deadline) before SIGKILL.
  if (!(pod.terminationGracePeriodSeconds >= grace + 5)) {
    problems.push(`worker: terminationGracePeriodSeconds ${pod.terminationGracePeriodSeconds} < --stop-grace-s (${grace}) + 5`);
  }
  const target = flag(c, "coordinator") || "";
  if (service && !target.startsWith(`${service.obj.metadata.name}:${service.obj.spec.ports[0].port}`)) {
    problems.push(`worker: --coordinator=${target} is not the Service gtgen-coordinator:${service.obj.spec.ports[0].port}`);
  }
  if (flag(c, "token-file") === undefined || !usesSecret(pod)) problems.push("worker: token not from the Secret");
}

if (problems.length) {
  for (const p of problems) console.error(`check: ${p}`);
  process.exit(1);
}
console.log(`check: ${objects.length} objects valid (${objects.map((o) => o.key + " " + o.obj.metadata.name).join(", ")})`);
