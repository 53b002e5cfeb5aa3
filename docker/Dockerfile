# risk_guidance on an official ROS 2 Kilted image: the interface package (colcon), both nodes and
# the CLI (cargo), and the rclpy harness's Python dependencies. Not built on the development
# machines (no Docker engine there); kept minimal.
FROM ros:kilted-ros-base

RUN apt-get update && apt-get install -y --no-install-recommends \
      curl ca-certificates build-essential python3-pip python3-numpy python3-yaml \
      ros-kilted-nav-msgs ros-kilted-geometry-msgs ros-kilted-rosgraph-msgs ros-kilted-sensor-msgs \
      ros-kilted-diagnostic-msgs ros-kilted-visualization-msgs \
    && rm -rf /var/lib/apt/lists/* \
    && pip3 install --break-system-packages 'rosbags==0.11.9' tifffile
RUN curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
ENV PATH=/root/.cargo/bin:$PATH

WORKDIR /ws
COPY . /ws/src/risk_guidance
RUN . /opt/ros/kilted/setup.sh \
    && colcon build --base-paths src/risk_guidance/msg --install-base /ws/install
RUN cd /ws/src/risk_guidance && cargo build --release --locked --bins \
    && ./target/release/risk-guidance export --out /ws/export

# Nodes and harness find the interface package through the workspace overlay.
RUN printf '#!/bin/bash\nset -e\n. /opt/ros/kilted/setup.bash\n. /ws/install/setup.bash\nexec "$@"\n' > /entrypoint.sh \
    && chmod +x /entrypoint.sh
ENV ROS_DISTRO=kilted
WORKDIR /ws/src/risk_guidance
ENTRYPOINT ["/entrypoint.sh"]
CMD ["./target/release/mpc_node", "--ros-args", "--params-file", "config/params.yaml"]
