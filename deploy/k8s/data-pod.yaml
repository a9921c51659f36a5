# A helper pod that mounts the shared volume, for copying the scene in and the frame out with
# `kubectl cp` (which runs tar inside the pod: the raytree image has it) and for looking
# around with `kubectl exec -it raytree-data -- sh`. It only sleeps; delete it when done:
#   kubectl delete pod raytree-data
apiVersion: v1
kind: Pod
metadata:
  name: raytree-data
  labels:
    app.kubernetes.io/name: raytree
    app.kubernetes.io/component: data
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
    - name: shell
      image: raytree:latest
      imagePullPolicy: IfNotPresent
      command: ["sh", "-c"]
      args:
        - |
          mkdir -p /data/scene /data/parts /data/out /data/frames
          exec sleep infinity
      resources:
        requests:
          cpu: 100m
          memory: 64Mi
      securityContext:
        allowPrivilegeEscalation: false
        capabilities:
          drop: ["ALL"]
      volumeMounts:
        - name: data
          mountPath: /data
