# Joins the tiles render-tiles.yaml wrote into one EXR:
#   raytree merge /data/parts/tile-*.exr -o /data/out/frame.exr
# `raytree merge` checks that the parts come from one render and cover the frame exactly once
# (a missing, doubled or foreign tile is refused, and nothing is written), so a stale part of
# an earlier render in /data/parts makes it fail rather than produce a wrong frame.
#
# Kubernetes has no dependencies between Jobs: apply this only after the render Job is
# complete (README.md beside this file):
#   kubectl wait --for=condition=complete job/raytree-tiles --timeout=2h
#   kubectl apply -f deploy/k8s/merge.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: raytree-merge
  labels:
    app.kubernetes.io/name: raytree
    app.kubernetes.io/component: merge
spec:
  completions: 1
  parallelism: 1
  # A merge that fails does so for a reason a retry does not cure (missing or mismatched
  # parts); one retry covers a pod lost with its node.
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: raytree
        app.kubernetes.io/component: merge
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
      containers:
        - name: raytree
          image: raytree:latest
          imagePullPolicy: IfNotPresent
          # Through sh -c because the glob needs a shell: Kubernetes passes args to the
          # program as they are, it expands no wildcards. The order the glob gives
          # (tile-0, tile-1, tile-10, tile-11, ..., tile-2) does not matter to merge. With no
          # part at all the pattern stays literal and merge reports the missing file.
          command: ["sh", "-c"]
          args:
            - |
              set -eu
              mkdir -p /data/out
              exec raytree merge /data/parts/tile-*.exr -o /data/out/frame.exr
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
