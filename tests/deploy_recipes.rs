//! The cluster recipes in `deploy/k8s/` agree with each other and with the raytree CLI.
//!
//! No cluster runs here, so nothing else would notice when an edit to one manifest breaks the
//! pipeline in a way Kubernetes itself accepts without complaint, only to render a wrong or
//! partial frame, or none, on a real cluster. Each field checked is one the pipeline relies on:
//!
//! - `kind: Job`, `apiVersion: batch/v1`, `completionMode: Indexed`: only an Indexed Job gives
//!   each pod its own `JOB_COMPLETION_INDEX` and completes when every index has succeeded once.
//! - `completions` equals the N of `--tile I/N`: fewer completions leave bands unrendered (merge
//!   then refuses), more start pods whose `--tile I/N` with I ≥ N raytree refuses. `parallelism`
//!   may be smaller (fewer pods at once) but more than `completions` is a slip.
//! - The tile index is `JOB_COMPLETION_INDEX`, and every `$(VAR)` in command/args is declared in
//!   the container's `env`: Kubernetes substitutes `$(VAR)` only for declared variables and
//!   passes anything else on as the literal text, which raytree would refuse as a tile.
//! - The tile output name contains the index (else the pods overwrite each other's part), and
//!   the merge Job's glob, run through a shell since Kubernetes expands no wildcards, matches
//!   exactly the N names the render Job writes, in the same folder.
//! - `restartPolicy: Never`: required by `backoffLimitPerIndex` and `podFailurePolicy`, and
//!   what makes a failed tile a new pod the Job controller counts.
//! - Every pod mounts the claim `pvc.yaml` defines (`metadata.name`) at the same path, and the
//!   scene and output paths lie under it: the pods share files only through that volume.
//! - Every container runs the same image: the tiles and the merge must be one raytree build.
//!
//! `deploy/slurm/render.sbatch`, when present, is checked for reading `SLURM_ARRAY_TASK_ID`.

use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

const INDEX_VAR: &str = "JOB_COMPLETION_INDEX";
/// Where the Job controller puts the completion index on each pod (annotation; also a label
/// since Kubernetes 1.28): the downward-API sources that give the index.
const INDEX_FIELD_PATHS: [&str; 2] = [
    "metadata.annotations['batch.kubernetes.io/job-completion-index']",
    "metadata.labels['batch.kubernetes.io/job-completion-index']",
];

fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn k8s_path(name: &str) -> PathBuf {
    repo_path("deploy/k8s").join(name)
}

/// The one YAML document of `deploy/k8s/<name>`.
fn load(name: &str) -> Yaml {
    let path = k8s_path(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut docs = YamlLoader::load_from_str(&text)
        .unwrap_or_else(|e| panic!("{} is not valid YAML: {e}", path.display()));
    assert_eq!(
        docs.len(),
        1,
        "{name}: expected exactly one YAML document, found {}",
        docs.len()
    );
    docs.remove(0)
}

/// Every `*.yaml` in deploy/k8s/ except the claim itself: the manifests that run pods.
fn pod_manifests() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(repo_path("deploy/k8s"))
        .expect("deploy/k8s/ exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| (n.ends_with(".yaml") || n.ends_with(".yml")) && n != "pvc.yaml")
        .collect();
    names.sort();
    assert!(
        names.len() >= 2,
        "deploy/k8s/ should hold at least the render and merge Jobs, found {names:?}"
    );
    names
}

fn str_at<'a>(y: &'a Yaml, what: &str, file: &str) -> &'a str {
    y.as_str()
        .unwrap_or_else(|| panic!("{file}: {what} should be a string, found {y:?}"))
}

fn int_at(y: &Yaml, what: &str, file: &str) -> i64 {
    y.as_i64()
        .unwrap_or_else(|| panic!("{file}: {what} should be an integer, found {y:?}"))
}

fn list(y: &Yaml) -> &[Yaml] {
    y.as_vec().map(Vec::as_slice).unwrap_or(&[])
}

fn strings(y: &Yaml, what: &str, file: &str) -> Vec<String> {
    list(y)
        .iter()
        .map(|v| match v {
            Yaml::String(s) => s.clone(),
            other => panic!(
                "{file}: {what} should hold strings (Kubernetes refuses a number there: quote \
                 it), found {other:?}"
            ),
        })
        .collect()
}

/// The pod spec of a Job (its template) or of a bare Pod.
fn pod_spec<'a>(doc: &'a Yaml, file: &str) -> &'a Yaml {
    match doc["kind"].as_str() {
        Some("Job") => &doc["spec"]["template"]["spec"],
        Some("Pod") => &doc["spec"],
        other => panic!("{file}: expected a Job or a Pod, found kind {other:?}"),
    }
}

fn assert_batch_job(doc: &Yaml, file: &str) {
    assert_eq!(
        doc["apiVersion"].as_str(),
        Some("batch/v1"),
        "{file}: apiVersion"
    );
    assert_eq!(doc["kind"].as_str(), Some("Job"), "{file}: kind");
    assert_eq!(
        doc["spec"]["template"]["spec"]["restartPolicy"].as_str(),
        Some("Never"),
        "{file}: the pod template's restartPolicy must be Never (a failed container becomes a \
         new pod the Job counts; backoffLimitPerIndex and podFailurePolicy require it)"
    );
}

/// Checks the Indexed-Job fields and returns `completions`.
fn assert_indexed(doc: &Yaml, file: &str) -> i64 {
    assert_batch_job(doc, file);
    let spec = &doc["spec"];
    assert_eq!(
        spec["completionMode"].as_str(),
        Some("Indexed"),
        "{file}: completionMode must be Indexed, or the pods get no {INDEX_VAR}"
    );
    let completions = int_at(&spec["completions"], "spec.completions", file);
    assert!(completions >= 1, "{file}: completions {completions}");
    if !spec["parallelism"].is_badvalue() {
        let parallelism = int_at(&spec["parallelism"], "spec.parallelism", file);
        assert!(
            (1..=completions).contains(&parallelism),
            "{file}: parallelism {parallelism} should be 1..=completions ({completions})"
        );
    }
    completions
}

struct Container {
    name: String,
    image: String,
    argv: Vec<String>,
    /// Names declared in `env`, with the fieldRef path when the value comes from one.
    env: Vec<(String, Option<String>)>,
    mounts: Vec<(String, String)>,
}

fn containers(spec: &Yaml, file: &str) -> Vec<Container> {
    let all: Vec<&Yaml> = list(&spec["initContainers"])
        .iter()
        .chain(list(&spec["containers"]))
        .collect();
    assert!(!all.is_empty(), "{file}: the pod has no containers");
    all.into_iter()
        .map(|c| {
            let name = str_at(&c["name"], "a container's name", file).to_string();
            let mut argv = strings(&c["command"], "command", file);
            argv.extend(strings(&c["args"], "args", file));
            Container {
                image: str_at(&c["image"], &format!("the image of {name}"), file).to_string(),
                env: list(&c["env"])
                    .iter()
                    .map(|e| {
                        (
                            str_at(&e["name"], "an env name", file).to_string(),
                            e["valueFrom"]["fieldRef"]["fieldPath"]
                                .as_str()
                                .map(str::to_string),
                        )
                    })
                    .collect(),
                mounts: list(&c["volumeMounts"])
                    .iter()
                    .map(|m| {
                        (
                            str_at(&m["name"], "a volumeMount's name", file).to_string(),
                            str_at(&m["mountPath"], "a mountPath", file).to_string(),
                        )
                    })
                    .collect(),
                argv,
                name,
            }
        })
        .collect()
}

/// How a container runs raytree: `shell` when through `sh -c SCRIPT` (then `words` are the
/// script's line that runs raytree, split at blanks and unquoted), else the argv itself.
struct Invocation {
    shell: bool,
    words: Vec<String>,
}

fn invocation(c: &Container) -> Option<Invocation> {
    let is_shell = |s: &str| matches!(s.rsplit('/').next(), Some("sh" | "bash" | "dash"));
    let raytree = |w: &str| w == "raytree" || w.ends_with("/raytree");
    if c.argv.len() >= 3 && is_shell(&c.argv[0]) && c.argv[1] == "-c" {
        let line = c.argv[2]
            .lines()
            .map(str::trim)
            .filter(|l| !l.starts_with('#'))
            .find(|l| l.split_whitespace().any(raytree))?;
        let words: Vec<String> = line
            .split_whitespace()
            .skip_while(|w| !raytree(w))
            .map(|w| w.trim_matches(|q| q == '"' || q == '\'').to_string())
            .collect();
        Some(Invocation { shell: true, words })
    } else if c.argv.first().is_some_and(|w| raytree(w)) {
        Some(Invocation {
            shell: false,
            words: c.argv.clone(),
        })
    } else {
        None
    }
}

/// The raytree invocation of the manifest's container that runs `raytree SUBCOMMAND`.
fn raytree_call(file: &str, subcommand: &str) -> (Container, Invocation) {
    let doc = load(file);
    containers(pod_spec(&doc, file), file)
        .into_iter()
        .find_map(|c| {
            let inv = invocation(&c)?;
            (inv.words.get(1).map(String::as_str) == Some(subcommand)).then_some((c, inv))
        })
        .unwrap_or_else(|| panic!("{file}: no container runs `raytree {subcommand}`"))
}

/// The value of `--name V` or `--name=V`.
fn option<'a>(words: &'a [String], name: &str) -> Option<&'a str> {
    words.iter().enumerate().find_map(|(i, w)| {
        if w == name {
            words.get(i + 1).map(String::as_str)
        } else {
            w.strip_prefix(name)?.strip_prefix('=')
        }
    })
}

/// The forms in which `text` can name the completion index: `$(VAR)` is Kubernetes'
/// substitution (exec form or shell), `$VAR` and `${VAR}` only mean it to a shell.
fn index_forms(shell: bool) -> Vec<String> {
    let mut forms = vec![format!("$({INDEX_VAR})")];
    if shell {
        forms.push(format!("${{{INDEX_VAR}}}"));
        forms.push(format!("${INDEX_VAR}"));
    }
    forms
}

/// Whether `text` uses the completion index: in a shell script any mention of the variable
/// (`$((JOB_COMPLETION_INDEX + 100))` too), else Kubernetes' `$(VAR)`.
fn names_index(text: &str, shell: bool) -> bool {
    if shell {
        text.contains(INDEX_VAR)
    } else {
        text.contains(&format!("$({INDEX_VAR})"))
    }
}

fn with_index(text: &str, shell: bool, i: i64) -> String {
    index_forms(shell).iter().fold(text.to_string(), |t, f| {
        t.replace(f.as_str(), &i.to_string())
    })
}

/// `$(NAME)` references in `text` that Kubernetes would try to substitute (`$$(` escapes one);
/// only environment-variable-like names, so a shell's `$((1 + 2))` or `$(date)` is left out.
fn k8s_references(text: &str) -> Vec<String> {
    let mut refs = Vec::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i + 1 < bytes.len() {
        if bytes[i] == b'$' && bytes[i + 1] == b'$' {
            i += 2;
            continue;
        }
        if bytes[i] == b'$' && bytes[i + 1] == b'(' {
            if let Some(len) = text[i + 2..].find(')') {
                let name = &text[i + 2..i + 2 + len];
                let env_like = name
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_uppercase() || c == '_')
                    && name
                        .chars()
                        .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_');
                if env_like {
                    refs.push(name.to_string());
                }
            }
        }
        i += 1;
    }
    refs
}

/// A `*`/`?` wildcard match of a whole path, as sh does within one folder.
fn glob_matches(pattern: &str, name: &str) -> bool {
    fn go(p: &[u8], n: &[u8]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(b'*'), _) => go(&p[1..], n) || (!n.is_empty() && n[0] != b'/' && go(p, &n[1..])),
            (Some(b'?'), Some(&c)) => c != b'/' && go(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    go(pattern.as_bytes(), name.as_bytes())
}

fn parent(path: &str) -> &str {
    path.rsplit_once('/').map_or("", |(dir, _)| dir)
}

/// The claim `pvc.yaml` defines.
fn claim_name() -> String {
    let pvc = load("pvc.yaml");
    assert_eq!(
        pvc["apiVersion"].as_str(),
        Some("v1"),
        "pvc.yaml: apiVersion"
    );
    assert_eq!(
        pvc["kind"].as_str(),
        Some("PersistentVolumeClaim"),
        "pvc.yaml: kind"
    );
    str_at(&pvc["metadata"]["name"], "metadata.name", "pvc.yaml").to_string()
}

/// The path at which every manifest mounts the claim (asserted to be one and the same).
fn data_mount() -> String {
    let claim = claim_name();
    let mut mount: Option<(String, String)> = None;
    for file in pod_manifests() {
        let doc = load(&file);
        let spec = pod_spec(&doc, &file);
        let volumes: Vec<&Yaml> = list(&spec["volumes"])
            .iter()
            .filter(|v| !v["persistentVolumeClaim"].is_badvalue())
            .collect();
        assert_eq!(
            volumes.len(),
            1,
            "{file}: expected one PersistentVolumeClaim volume"
        );
        let claimed = str_at(
            &volumes[0]["persistentVolumeClaim"]["claimName"],
            "claimName",
            &file,
        );
        assert_eq!(
            claimed, claim,
            "{file}: mounts claim {claimed:?}, pvc.yaml defines {claim:?}"
        );
        let volume = str_at(&volumes[0]["name"], "the volume's name", &file);
        for c in containers(spec, &file) {
            let at: Vec<&str> = c
                .mounts
                .iter()
                .filter(|(name, _)| name == volume)
                .map(|(_, path)| path.as_str())
                .collect();
            assert_eq!(
                at.len(),
                1,
                "{file}: container {} should mount volume {volume:?} once, mounts {:?}",
                c.name,
                c.mounts
            );
            match &mount {
                None => mount = Some((at[0].to_string(), file.clone())),
                Some((path, first)) => assert_eq!(
                    at[0], path,
                    "{file}: container {} mounts the claim at {}, {first} at {path}",
                    c.name, at[0]
                ),
            }
        }
    }
    mount.expect("some manifest mounts the claim").0
}

fn assert_under(path: &str, mount: &str, what: &str, file: &str) {
    assert!(
        path.starts_with(&format!("{}/", mount.trim_end_matches('/'))),
        "{file}: {what} {path:?} is not on the shared volume (mounted at {mount})"
    );
}

#[test]
fn the_claim_is_shared_read_write_by_all_pods() {
    let pvc = load("pvc.yaml");
    let modes = strings(&pvc["spec"]["accessModes"], "spec.accessModes", "pvc.yaml");
    assert!(
        modes.iter().any(|m| m == "ReadWriteMany"),
        "pvc.yaml: the render pods run at once on any node and all write: ReadWriteMany, \
         found {modes:?}"
    );
    str_at(
        &pvc["spec"]["resources"]["requests"]["storage"],
        "spec.resources.requests.storage",
        "pvc.yaml",
    );
    let mount = data_mount();
    assert_eq!(mount, "/data", "the README and the commands use /data");
}

#[test]
fn the_tile_job_is_indexed_and_its_tile_count_is_its_completions() {
    let file = "render-tiles.yaml";
    let doc = load(file);
    let completions = assert_indexed(&doc, file);
    let (container, call) = raytree_call(file, "render");

    let tile = option(&call.words, "--tile")
        .unwrap_or_else(|| panic!("{file}: raytree render has no --tile"));
    let (index, count) = tile
        .rsplit_once('/')
        .unwrap_or_else(|| panic!("{file}: --tile {tile:?} is not I/N"));
    assert!(
        index_forms(call.shell).contains(&index.to_string()),
        "{file}: the tile index {index:?} should be the Job's {INDEX_VAR} \
         (as $({INDEX_VAR}){})",
        if call.shell {
            " or $VAR in the shell"
        } else {
            ""
        }
    );
    let count: i64 = count
        .parse()
        .unwrap_or_else(|_| panic!("{file}: the N of --tile {tile:?} should be a number"));
    assert_eq!(
        count, completions,
        "{file}: --tile …/{count} but completions: {completions}: every band must be one \
         index of the Job"
    );

    if index.starts_with("$(") {
        let (_, field) = container
            .env
            .iter()
            .find(|(name, _)| name == INDEX_VAR)
            .unwrap_or_else(|| {
                panic!(
                    "{file}: $({INDEX_VAR}) is substituted only when {} declares it in env",
                    container.name
                )
            });
        if let Some(field) = field {
            assert!(
                INDEX_FIELD_PATHS.contains(&field.as_str()),
                "{file}: {INDEX_VAR} comes from {field:?}, not the completion index"
            );
        }
    }

    let out = option(&call.words, "-o")
        .or_else(|| option(&call.words, "--output"))
        .unwrap_or_else(|| panic!("{file}: raytree render has no -o"));
    assert!(
        names_index(out, call.shell),
        "{file}: the output {out:?} does not contain the index: the tiles would overwrite \
         one another"
    );
    let names: Vec<String> = (0..completions)
        .map(|i| with_index(out, call.shell, i))
        .collect();
    let mut unique = names.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "{file}: tile names {names:?}");
}

#[test]
fn every_substituted_variable_is_declared() {
    for file in pod_manifests() {
        let doc = load(&file);
        for c in containers(pod_spec(&doc, &file), &file) {
            for arg in &c.argv {
                for name in k8s_references(arg) {
                    assert!(
                        c.env.iter().any(|(declared, _)| *declared == name),
                        "{file}: container {} uses $({name}) but does not declare {name} in \
                         env, so Kubernetes passes the text \"$({name})\" on unchanged",
                        c.name
                    );
                }
            }
            for (name, field) in &c.env {
                if name == INDEX_VAR {
                    assert!(
                        field
                            .as_deref()
                            .is_some_and(|f| INDEX_FIELD_PATHS.contains(&f)),
                        "{file}: {} sets {INDEX_VAR} from {field:?}: it must come from the \
                         pod's completion index",
                        c.name
                    );
                }
            }
        }
    }
}

#[test]
fn the_merge_glob_takes_exactly_the_tiles_the_render_writes() {
    let render_file = "render-tiles.yaml";
    let render = load(render_file);
    let completions = int_at(&render["spec"]["completions"], "completions", render_file);
    let (_, render_call) = raytree_call(render_file, "render");
    let out = option(&render_call.words, "-o").expect("render -o");
    let tiles: Vec<String> = (0..completions)
        .map(|i| with_index(out, render_call.shell, i))
        .collect();

    let file = "merge.yaml";
    let doc = load(file);
    assert_batch_job(&doc, file);
    assert_ne!(
        doc["spec"]["completionMode"].as_str(),
        Some("Indexed"),
        "{file}: one merge, not one per index"
    );
    if let Some(n) = doc["spec"]["completions"].as_i64() {
        assert_eq!(n, 1, "{file}: completions");
    }
    let (_, call) = raytree_call(file, "merge");
    let merged = option(&call.words, "-o")
        .or_else(|| option(&call.words, "--output"))
        .unwrap_or_else(|| panic!("{file}: raytree merge has no -o"));
    let mut inputs = Vec::new();
    let mut words = call.words[2..].iter();
    while let Some(w) = words.next() {
        if w == "-o" || w == "--output" {
            words.next();
        } else if !w.starts_with('-') {
            inputs.push(w.as_str());
        }
    }
    let globs: Vec<&str> = inputs
        .iter()
        .copied()
        .filter(|w| w.contains('*') || w.contains('?'))
        .collect();
    assert!(
        !globs.is_empty(),
        "{file}: raytree merge should take the parts by a glob, takes {inputs:?}"
    );
    assert!(
        call.shell,
        "{file}: the glob {globs:?} needs a shell (command: [sh, -c]): Kubernetes passes \
         args unexpanded"
    );
    for tile in &tiles {
        assert!(
            globs.iter().any(|g| glob_matches(g, tile)),
            "{file}: the glob {globs:?} does not take the part {tile:?} that {render_file} writes"
        );
    }
    for g in &globs {
        assert_eq!(
            parent(g),
            parent(out),
            "{file}: merges from {:?}, {render_file} writes its parts to {:?}",
            parent(g),
            parent(out)
        );
        assert!(
            !glob_matches(g, merged),
            "{file}: the merged frame {merged:?} would match the parts' glob {g:?} next time"
        );
    }
    let mount = data_mount();
    assert_under(out, &mount, "the parts", render_file);
    assert_under(merged, &mount, "the merged frame", file);
}

#[test]
fn scene_and_outputs_are_on_the_volume_and_the_images_agree() {
    let mount = data_mount();
    let mut image: Option<(String, String)> = None;
    for file in pod_manifests() {
        let doc = load(&file);
        for c in containers(pod_spec(&doc, &file), &file) {
            match &image {
                None => image = Some((c.image.clone(), file.clone())),
                Some((first, first_file)) => assert_eq!(
                    &c.image, first,
                    "{file}: container {} runs {:?}, {first_file} runs {first:?}: the \
                     tiles and the merge must be one build",
                    c.name, c.image
                ),
            }
            let Some(call) = invocation(&c) else {
                continue;
            };
            if call.words.get(1).map(String::as_str) == Some("render") {
                let scene = call.words.get(2).filter(|w| !w.starts_with('-'));
                let scene = scene.unwrap_or_else(|| panic!("{file}: render names no scene"));
                assert_under(scene, &mount, "the scene", &file);
            }
            if let Some(out) = option(&call.words, "-o") {
                assert_under(out, &mount, "the output", &file);
            }
        }
    }
    let dockerfile =
        std::fs::read_to_string(k8s_path("Dockerfile")).expect("deploy/k8s/Dockerfile");
    assert!(
        dockerfile.contains("/usr/local/bin/raytree"),
        "the Dockerfile should install the binary at /usr/local/bin/raytree (on PATH, as the \
         manifests' `raytree` command expects)"
    );
}

#[test]
fn the_frames_job_renders_frame_index() {
    let file = "render-frames.yaml";
    if !k8s_path(file).exists() {
        eprintln!("deploy/k8s/{file} absent: skipped");
        return;
    }
    let doc = load(file);
    assert_indexed(&doc, file);
    let (_, call) = raytree_call(file, "render");
    assert!(
        option(&call.words, "--tile").is_none(),
        "{file}: whole frames, no --tile"
    );
    let frame = option(&call.words, "--frame")
        .unwrap_or_else(|| panic!("{file}: raytree render has no --frame"));
    assert!(
        names_index(frame, call.shell),
        "{file}: --frame {frame:?} should come from {INDEX_VAR}"
    );
    let out = option(&call.words, "-o").unwrap_or_else(|| panic!("{file}: no -o"));
    assert!(
        out.contains('#') || names_index(out, call.shell),
        "{file}: -o {out:?} has no run of '#' for the frame number: the frames would \
         overwrite one another"
    );
}

#[test]
fn the_slurm_array_script_reads_its_task_id() {
    let path = repo_path("deploy/slurm/render.sbatch");
    let Ok(script) = std::fs::read_to_string(&path) else {
        eprintln!("{} absent: skipped", path.display());
        return;
    };
    assert!(
        script.contains("SLURM_ARRAY_TASK_ID"),
        "{}: an array task must read SLURM_ARRAY_TASK_ID to know its tile",
        path.display()
    );
    // When both are literal, the array's size must be the N of --tile I/N.
    let array = script
        .lines()
        .filter(|l| l.trim_start().starts_with("#SBATCH"))
        .flat_map(|l| l.split_whitespace())
        .find_map(|w| w.strip_prefix("--array="))
        .map(|v| v.split('%').next().unwrap_or(v))
        .and_then(|v| {
            let (a, b) = v.split_once('-')?;
            Some(b.parse::<i64>().ok()? - a.parse::<i64>().ok()? + 1)
        });
    let words: Vec<&str> = script
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .flat_map(|l| l.split_whitespace())
        .collect();
    let tiles = words
        .iter()
        .position(|w| *w == "--tile")
        .and_then(|i| words.get(i + 1))
        .and_then(|v| v.trim_matches(|q| q == '"' || q == '\'').rsplit_once('/'))
        .and_then(|(_, n)| n.parse::<i64>().ok());
    if let (Some(array), Some(tiles)) = (array, tiles) {
        assert_eq!(
            array,
            tiles,
            "{}: --array gives {array} tasks, --tile …/{tiles}",
            path.display()
        );
    }
}

#[test]
fn the_helpers_parse_what_the_manifests_hold() {
    assert!(glob_matches(
        "/data/parts/tile-*.exr",
        "/data/parts/tile-12.exr"
    ));
    assert!(!glob_matches(
        "/data/parts/tile-*.exr",
        "/data/out/frame.exr"
    ));
    assert!(!glob_matches("/data/*.exr", "/data/parts/tile-0.exr"));
    assert_eq!(
        k8s_references("$(JOB_COMPLETION_INDEX)/4 $$(ESCAPED) $((1 + 2)) $(date)"),
        ["JOB_COMPLETION_INDEX"]
    );
    assert_eq!(
        with_index("tile-$(JOB_COMPLETION_INDEX).exr", false, 3),
        "tile-3.exr"
    );
    assert_eq!(
        with_index("tile-${JOB_COMPLETION_INDEX}.exr", true, 3),
        "tile-3.exr"
    );
    let words: Vec<String> = ["raytree", "render", "--tile=1/4", "-o", "x.exr"]
        .map(String::from)
        .to_vec();
    assert_eq!(option(&words, "--tile"), Some("1/4"));
    assert_eq!(option(&words, "-o"), Some("x.exr"));
}
