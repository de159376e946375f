# The bearer token of coordinator and workers. Do not commit a real token:
# make the Secret from a file instead (README.md):
#   kubectl create secret generic gtgen-token --from-file=token=./token
# This manifest is the shape of that Secret, with a placeholder value.
apiVersion: v1
kind: Secret
metadata:
  name: gtgen-token
  labels:
    app.kubernetes.io/name: gtgen
type: Opaque
stringData:
  token: REPLACE-WITH-A-RANDOM-TOKEN
