# Runs a gradbed sweep as a Kubernetes Indexed Job: pod i (JOB_COMPLETION_INDEX, from 0)
# runs shard i+1 of 16 and writes its own file on a shared volume. Retried pods resume
# their shard file. When the Job completes, merge and report (one command, any pod or
# machine that mounts the volume):
#
#   gradbed merge /results/shard-*.jsonl --out /results/merged.jsonl
#   gradbed stress stress/default.toml --out /results/merged.jsonl --resume   # exit 1: breached
#
# The image is gradbed's repository with `cargo build --release` done, run from its root.
apiVersion: batch/v1
kind: Job
metadata:
  name: gradbed-stress
spec:
  completionMode: Indexed
  completions: 16          # = N, the number of shards
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: gradbed
          image: registry.example.com/gradbed:latest
          workingDir: /gradbed
          command: ["/bin/sh", "-c"]
          args:
            - >-
              K=$((JOB_COMPLETION_INDEX + 1));
              exec ./target/release/gradbed stress stress/default.toml
              --out /results/shard-$K-of-16.jsonl --shard $K/16
              --jobs 4 --resume --no-plots
          resources:
            requests: { cpu: "4", memory: 2Gi }
            limits: { cpu: "4", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: gradbed-results
