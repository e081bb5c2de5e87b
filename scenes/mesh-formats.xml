<!-- Mesh files: an ASCII PLY without normals (computed angle-weighted), a binary PLY glass torus under a non-uniform scale, shape 1 of a serialized file, and a cube. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 2.5, 7.5" target="0, 0.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="6"/>
            <translate y="-1"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world">
            <scale x="6" y="3"/>
            <translate y="2" z="-3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.3, 0.6"/></bsdf>
    </shape>

    <shape type="ply" id="blob">
        <string name="filename" value="meshes/blob.ply"/>
        <transform name="to_world">
            <scale value="0.8"/>
            <translate x="-2.2" y="-0.1" z="0.3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
    </shape>
    <shape type="ply" id="torus">
        <string name="filename" value="meshes/torus-binary.ply"/>
        <transform name="to_world">
            <scale x="1" y="1.6" z="0.8"/>
            <rotate x="1" angle="70"/>
            <translate x="0" y="0.3" z="0.5"/>
        </transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <shape type="serialized" id="gold_octahedron">
        <string name="filename" value="meshes/two-shapes.serialized"/>
        <integer name="shape_index" value="1"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world">
            <scale value="0.8"/>
            <rotate y="1" angle="30"/>
            <translate x="2.2" y="-0.2" z="0.2"/>
        </transform>
        <bsdf type="conductor">
            <rgb name="eta" value="0.143119, 0.374957, 1.44248"/>
            <rgb name="k" value="3.98316, 2.38572, 1.60322"/>
        </bsdf>
    </shape>
    <shape type="cube" id="cube">
        <transform name="to_world">
            <scale value="0.45"/>
            <rotate y="1" angle="35"/><rotate x="1" angle="20"/>
            <translate x="-0.6" y="-0.5" z="2"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.7, 0.3"/></bsdf>
    </shape>

    <emitter type="point">
        <point name="position" x="2" y="4" z="4"/>
        <rgb name="intensity" value="30, 30, 30"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-3" y="3" z="2"/>
        <rgb name="intensity" value="12, 12, 12"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.05, 0.08"/>
    </emitter>
</scene>
