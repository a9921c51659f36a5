# The one volume every raytree pod mounts at /data:
#   /data/scene/   the input scene (copied in through the helper pod, data-pod.yaml)
#   /data/parts/   the tiles the Indexed render Job writes (tile-0.exr ... tile-<N-1>.exr)
#   /data/out/     the merged frame (frame.exr)
#   /data/frames/  the frames variant's output (render-frames.yaml)
#
# ReadWriteMany because the render pods run at the same time, possibly on different nodes, and
# all write to it. That needs a storage class that offers RWX (NFS, CephFS, Longhorn RWX,
# AWS EFS, Azure Files, GKE Filestore, ...): set storageClassName below to one of yours
# (`kubectl get storageclass`); left out, the cluster's default class is used, and many
# defaults are block storage that only binds ReadWriteOnce. On a one-node cluster (kind,
# minikube, k3s) ReadWriteOnce works too: it limits the volume to one node, not one pod.
#
# Size: the scene plus the parts plus the frame. A 1920x1080 frame with the default layers
# (RGBA, Z, N, albedo; ZIP) is tens of MB, the parts about as much again; 10Gi leaves room for
# textured scenes and frame sequences.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: raytree-data
  labels:
    app.kubernetes.io/name: raytree
spec:
  accessModes:
    - ReadWriteMany
  # storageClassName: nfs-client
  resources:
    requests:
      storage: 10Gi
