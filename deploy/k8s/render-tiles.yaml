# One frame rendered as N horizontal bands ("tiles") by an Indexed Job: pod I runs
#   raytree render SCENE ... --tile I/N -o /data/parts/tile-I.exr
# for I = 0 .. N-1, and merge.yaml then joins the parts into /data/out/frame.exr, bit-identical
# to a single-process render of the same options. See README.md beside this file.
#
# N appears three times and all three must agree (tests/deploy_recipes.rs checks it):
#   spec.completions, the /N of --tile, and (normally) spec.parallelism.
# parallelism may be smaller than completions (fewer pods at a time); never larger.
#
# Every tile must be rendered with the same scene and options: `raytree merge` refuses parts
# of different renders. They share this one pod template, so they do.
apiVersion: batch/v1
kind: Job
metadata:
  name: raytree-tiles
  labels:
    app.kubernetes.io/name: raytree
    app.kubernetes.io/component: render-tiles
spec:
  # Indexed: each pod gets its own index 0..completions-1 (annotation
  # batch.kubernetes.io/job-completion-index, env JOB_COMPLETION_INDEX), and the Job is
  # complete only when every index has succeeded once.
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # Retries are counted per index (Kubernetes >= 1.29; GA in 1.33): a tile whose pod fails is
  # retried up to 2 more times without using up the other tiles' retries, and
  # maxFailedIndexes: 0 ends the whole Job as soon as one tile has failed for good, since a
  # frame with a band missing cannot be merged.
  # On a cluster older than 1.29, delete backoffLimitPerIndex, maxFailedIndexes and the
  # FailIndex rule below, and set `backoffLimit: 8` (retries shared by all indexes) instead.
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  # raytree's exit codes: 2 bad usage and 3 a scene problem fail the same way every time, so
  # such a tile is failed at once instead of retried; 4 (output not writable: a volume hiccup)
  # and 5 (Embree or render failure) are retried. A pod evicted or preempted (node drain,
  # spot reclaim) is not counted against its tile at all. With a podFailurePolicy a failed
  # pod's replacement starts only once it has fully terminated (podReplacementPolicy: Failed),
  # so two pods never write the same tile at once (and the EXR is renamed into place anyway).
  podFailurePolicy:
    rules:
      - action: FailIndex
        onExitCodes:
          containerName: raytree
          operator: In
          values: [2, 3]
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    metadata:
      labels:
        app.kubernetes.io/name: raytree
        app.kubernetes.io/component: render-tiles
    spec:
      # Required by Indexed Jobs with backoffLimitPerIndex and by podFailurePolicy: a failed
      # container is not restarted in place; the Job controller makes a new pod for the index.
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The volume's files belong to this group, so every pod can write /data/parts.
        # (Some NFS provisioners ignore fsGroup: see README.md, "Permissions".)
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: raytree-data
      initContainers:
        # raytree does not create the output's folder; all N pods run this, mkdir -p is
        # idempotent.
        - name: mkdir-parts
          image: raytree:latest
          imagePullPolicy: IfNotPresent
          command: ["mkdir", "-p", "/data/parts"]
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
      containers:
        - name: raytree
          # A placeholder: the image built from deploy/k8s/Dockerfile. For a real cluster push
          # it to a registry the nodes can pull from and put that name here and in merge.yaml,
          # render-frames.yaml and data-pod.yaml (the test checks they agree), preferably with
          # a version tag instead of :latest. IfNotPresent lets a kind/minikube cluster use an
          # image loaded into its nodes (`kind load docker-image raytree:latest`).
          image: raytree:latest
          imagePullPolicy: IfNotPresent
          # Why the index comes from an env entry declared here: Kubernetes replaces $(VAR) in
          # command/args only for variables declared in this container's `env` (an undeclared
          # one stays as the literal text "$(JOB_COMPLETION_INDEX)"). The Job controller does
          # inject JOB_COMPLETION_INDEX (Kubernetes >= 1.22), but declaring it ourselves, from
          # the completion-index annotation every version puts on the pod, makes the
          # substitution hold everywhere and keeps the command an exec-form argv: no shell, no
          # quoting, and the exact arguments show in `kubectl describe pod`. (The controller
          # leaves an entry of that name alone when the container already declares one.)
          env:
            - name: JOB_COMPLETION_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
          command: ["raytree"]
          args:
            - render
            - /data/scene/glass-bunny.glb
            - --width
            - "1920"
            - --height
            - "1080"
            - --spp
            - "4"
            - --max-depth
            - "8"
            # As many render threads as the CPU request (raytree's default is one per core of
            # the node, which oversubscribes a shared node).
            - --threads
            - "2"
            - -q
            - --tile
            - $(JOB_COMPLETION_INDEX)/4
            - -o
            - /data/parts/tile-$(JOB_COMPLETION_INDEX).exr
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
