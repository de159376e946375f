# Workers: a Deployment that scales (kubectl scale deployment gtgen-worker
# --replicas=N). A deleted pod (scale-down, rollout, node drain) gets SIGTERM:
# the worker gives back at once the tasks it has not started, lets the
# running solves finish within --stop-grace-s and reports them, gives back
# whatever is still running then, and exits. The grace period below covers
# --stop-grace-s plus the give-back calls.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gtgen-worker
  labels:
    app.kubernetes.io/name: gtgen
    app.kubernetes.io/component: worker
spec:
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: gtgen
      app.kubernetes.io/component: worker
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 25%
      maxSurge: 25%
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gtgen
        app.kubernetes.io/component: worker
    spec:
      terminationGracePeriodSeconds: 30  # > --stop-grace-s (20) + give-back calls (5 s each at most)
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: worker
          image: gtgen:latest
          imagePullPolicy: IfNotPresent
          command: ["gtgen-worker"]
          args:
            - --coordinator=gtgen-coordinator:50051
            - --token-file=/etc/gtgen/token
            - --threads=1
            - --nominal-threads=1
            - --stop-grace-s=20
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 1Gi
          volumeMounts:
            - name: token
              mountPath: /etc/gtgen
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: gtgen-token
            defaultMode: 0400
