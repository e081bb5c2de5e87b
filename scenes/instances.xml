<!-- Scene structure: <path>, nested <include>s, forward <ref>s and a shapegroup (a PLY mesh and a cube) placed by five instances, one of them mirrored. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <path value="meshes"/>
    <include filename="include/instance-materials.xml"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 3, 7" target="0, 0, 0" up="0, 1, 0"/>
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

    <!-- Found through <path value="meshes"/>; refers to BSDFs defined in the included file and later in this one. -->
    <shape type="shapegroup" id="blob_on_cube">
        <shape type="ply">
            <string name="filename" value="blob.ply"/>
            <transform name="to_world">
                <scale value="0.5"/>
                <translate y="0.45"/>
            </transform>
            <ref id="matte_orange"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale value="0.3"/>
                <translate y="-0.4"/>
            </transform>
            <ref id="matte_teal"/>
        </shape>
    </shape>

    <shape type="instance" id="i0">
        <ref id="blob_on_cube"/>
        <transform name="to_world"><translate x="-2.4" y="-0.3"/></transform>
    </shape>
    <shape type="instance" id="i1">
        <ref id="blob_on_cube"/>
        <transform name="to_world"><rotate y="1" angle="40"/><translate x="-0.8" y="-0.3" z="-1.2"/></transform>
    </shape>
    <shape type="instance" id="i2">
        <ref id="blob_on_cube"/>
        <transform name="to_world"><scale x="-1" y="1" z="1"/><translate x="0.8" y="-0.3" z="-1.2"/></transform>
    </shape>
    <shape type="instance" id="i3">
        <ref id="blob_on_cube"/>
        <transform name="to_world"><scale value="1.3"/><translate x="2.4" y="-0.1"/></transform>
    </shape>
    <shape type="instance" id="i4">
        <ref id="blob_on_cube"/>
        <transform name="to_world"><scale value="0.6"/><rotate x="1" angle="20"/><translate x="0.1" y="-0.6" z="1.6"/></transform>
    </shape>

    <shape type="sphere" id="glass_ball">
        <point name="center" x="-1.2" y="-0.45" z="1.8"/>
        <float name="radius" value="0.55"/>
        <ref id="glass"/>
    </shape>
    <shape type="rectangle" id="mirror">
        <transform name="to_world">
            <scale x="2.5" y="1.5"/>
            <translate y="0.5" z="-3"/>
        </transform>
        <include filename="include/mirror-bsdf.xml"/>
    </shape>

    <bsdf type="diffuse" id="matte_teal"><rgb name="reflectance" value="0.1, 0.55, 0.5"/></bsdf>
    <bsdf type="diffuse" id="floor_grey"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf>

    <emitter type="point">
        <point name="position" x="2" y="4" z="4"/>
        <rgb name="intensity" value="35, 35, 35"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-3" y="3.5" z="1"/>
        <rgb name="intensity" value="15, 15, 15"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.05, 0.08"/>
    </emitter>
</scene>
