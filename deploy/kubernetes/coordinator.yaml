# The coordinator: one replica (one coordinator per database file; the
# database lock refuses a second), its SQLite file on a persistent volume,
# gRPC health probes, and a Service that workers and clients dial.
apiVersion: v1
kind: Service
metadata:
  name: gtgen-coordinator
  labels:
    app.kubernetes.io/name: gtgen
    app.kubernetes.io/component: coordinator
spec:
  selector:
    app.kubernetes.io/name: gtgen
    app.kubernetes.io/component: coordinator
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: gtgen-coordinator
  labels:
    app.kubernetes.io/name: gtgen
    app.kubernetes.io/component: coordinator
spec:
  replicas: 1  # never more: one coordinator per database
  serviceName: gtgen-coordinator
  podManagementPolicy: OrderedReady
  selector:
    matchLabels:
      app.kubernetes.io/name: gtgen
      app.kubernetes.io/component: coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gtgen
        app.kubernetes.io/component: coordinator
    spec:
      # SIGTERM: lease nothing more, wait up to --drain-ms for the leased
      # tasks to be completed or given back, then stop. Longer than the drain.
      terminationGracePeriodSeconds: 40
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: coordinator
          image: gtgen:latest  # built from deploy/kubernetes/Dockerfile
          imagePullPolicy: IfNotPresent
          command: ["gtgen-coordinator"]
          args:
            - --db=/data/gtgen.db
            - --listen=0.0.0.0:50051
            - --token-file=/etc/gtgen/token
            - --drain-ms=25000
            - --lease-ms=30000
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
          # The standard grpc.health.v1 service (open without the token).
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60  # recovery of a large database may take a while
          readinessProbe:
            grpc:
              port: 50051
              service: gtgen.v1.WorkerService
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
            - name: token
              mountPath: /etc/gtgen
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: gtgen-token
            defaultMode: 0400
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]  # SQLite needs local locking: not a shared (NFS) volume
        resources:
          requests:
            storage: 10Gi
