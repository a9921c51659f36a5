# The frames variant: an animation rendered one whole frame per pod, no tiles and no merge.
# Pod I of the Indexed Job renders frame I:
#   raytree render SCENE ... --frame I --fps 24 -o /data/frames/shot.####.exr
# and the run of '#' in -o becomes the frame number, zero-padded (shot.0007.exr). 41 frames
# (0..40, as `--frames 0..40` in the top README) on 4 pods at a time: completions is the
# frame count, parallelism how many render at once.
#
# Frames start at 0 because the completion index does. For frames A..B, set
# completions: B-A+1 and shift the index in a shell, e.g.
#   command: ["sh", "-c"]
#   args: ['exec raytree render ... --frame "$((JOB_COMPLETION_INDEX + A))" -o /data/frames/shot.####.exr']
# (sh sees $JOB_COMPLETION_INDEX from the environment; no $(VAR) substitution involved).
#
# Many short frames per pod amortise the scene load better: `--frames A..B` renders a range
# in one process, so an index can also take a chunk of frames. See README.md beside this file.
apiVersion: batch/v1
kind: Job
metadata:
  name: raytree-frames
  labels:
    app.kubernetes.io/name: raytree
    app.kubernetes.io/component: render-frames
spec:
  completionMode: Indexed
  completions: 41
  parallelism: 4
  # As in render-tiles.yaml (Kubernetes >= 1.29; on older clusters delete these two and the
  # FailIndex rule, and set backoffLimit instead). A frame that fails for good does not spoil
  # the others, so here a few may fail before the Job gives up; which ones the Job's status
  # lists (`kubectl get job raytree-frames -o jsonpath='{.status.failedIndexes}'`).
  backoffLimitPerIndex: 2
  maxFailedIndexes: 5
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
        app.kubernetes.io/component: render-frames
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: raytree-data
      initContainers:
        - name: mkdir-frames
          image: raytree:latest
          imagePullPolicy: IfNotPresent
          command: ["mkdir", "-p", "/data/frames"]
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
      containers:
        - name: raytree
          image: raytree:latest
          imagePullPolicy: IfNotPresent
          # Declared so that Kubernetes substitutes $(JOB_COMPLETION_INDEX) in args (see
          # render-tiles.yaml).
          env:
            - name: JOB_COMPLETION_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
          command: ["raytree"]
          args:
            - render
            - /data/scene/InterpolationTest/InterpolationTest.gltf
            - --width
            - "1920"
            - --height
            - "1080"
            - --spp
            - "4"
            - --threads
            - "2"
            - -q
            - --frame
            - $(JOB_COMPLETION_INDEX)
            - --fps
            - "24"
            - -o
            - /data/frames/shot.####.exr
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
